"""Result.delta, the true lumped uncertainty the nominal model misses (cyltrack.sim.uncertainty)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import cyltrack as ct
from cyltrack.control import REGISTRY
from cyltrack.sim import Sine, Step
from test_control_closed_loop import ARM, MISMATCH, lumped_uncertainty

REF = ct.reference.Sinusoid(amplitude=(math.pi / 6, 0.15, 0.15), frequency=1.0,
                            offset=(0, 0.375, 0.6))


@pytest.mark.parametrize("name", [n for n, c in REGISTRY.items() if c.delta_form is not None])
def test_laws_reporting_delta_have_lambda_as_their_first_gain(name: str) -> None:
    # the uncertainty kernel reads λ from gains[0:3]
    first = dataclasses.fields(REGISTRY[name].gains_type)[0]
    assert first.name == "lam"


def test_delta_is_none_for_laws_off_the_sliding_surface() -> None:
    for name in ("pid", "ctc", "pd-gravity"):
        res = ct.simulate(ARM, ct.control.make(name), REF, 0.2)
        assert res.delta is None


def test_exact_model_delta_is_minus_the_disturbance() -> None:
    dist = [Step(3, 40.0, onset=0.1), Sine(1, 2.0, 3.0)]
    res = ct.simulate(ARM, ct.control.make("smc"), REF, 0.5, disturbance=dist)
    assert res.delta is not None
    np.testing.assert_allclose(res.delta, -res.d, rtol=0, atol=1e-9)


def test_mismatch_delta_matches_the_closed_form() -> None:
    res = ct.simulate(MISMATCH, ct.control.make("asmc-nn"), REF, 2.0, nominal=ARM)
    assert res.delta is not None
    expected = lumped_uncertainty(res, MISMATCH.params, ARM.params)
    np.testing.assert_allclose(res.delta, expected, rtol=1e-12, atol=1e-9)
    assert np.abs(res.delta).max(axis=0).min() > 1.0  # not trivially zero


def test_printed_delta_uses_the_desired_motion_and_no_friction() -> None:
    res = ct.simulate(MISMATCH, ct.control.make("smc-paper"), REF, 0.05, nominal=ARM)
    assert res.delta is not None
    p, m = MISMATCH.params, ARM.params
    k = 20
    q3 = res.q[k, 2]
    dm = np.array([(p.J0 + p.m3 * (q3 - p.c3) ** 2) - (m.J0 + m.m3 * (q3 - m.c3) ** 2),
                   (p.m2 + p.m3) - (m.m2 + m.m3), p.m3 - m.m3])
    dh = p.m3 * (q3 - p.c3) - m.m3 * (q3 - m.c3)
    qd, v = res.qd[k], res.qd_d[k]
    dc = np.array([dh * (qd[2] * v[0] + qd[0] * v[2]), 0.0, -dh * qd[0] * v[0]])
    dg = np.array([0.0, (p.m2 + p.m3 - m.m2 - m.m3) * p.g, 0.0])
    np.testing.assert_allclose(res.delta[k], dm * res.qdd_d[k] + dc + dg, rtol=1e-12, atol=1e-9)


def test_delta_is_in_the_frame() -> None:
    res = ct.simulate(ARM, ct.control.make("smc"), REF, 0.1)
    cols = res.to_frame().columns
    assert {"delta1", "delta2", "delta3"} <= set(cols)
