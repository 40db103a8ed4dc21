"""Robustness margins (cyltrack.margins): closed forms on an exact model with a known disturbance,
and the residual and Levant conditions recomputed from the result's own arrays."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cyltrack as ct
from cyltrack import margins
from cyltrack.model.dynamics import mass_diag_s
from cyltrack.sim.disturbance import Step

ARM = ct.CylindricalArm()
REF = ct.reference.Constant((0.2, 0.4, 0.6))


def _run(name: str, amplitude: float, **gains: float) -> ct.Result:
    # exact model (nominal = plant): Δ is the disturbance alone, Δ_3 = −amplitude from t = 0
    return ct.simulate(ARM, ct.control.make(name, **gains), REF, 0.5,
                       disturbance=Step(joint=3, amplitude=amplitude))


@pytest.mark.parametrize(("amplitude", "holds"), [(30.0, True), (80.0, False)])
def test_smc_reaching_condition_is_k_against_the_disturbance(amplitude: float,
                                                             holds: bool) -> None:
    res = _run("smc", amplitude)
    got = margins.margins(res)
    assert [m.joint for m in got] == [1, 2, 3]
    m3 = got[2]
    assert m3.available == 50.0
    assert m3.required == pytest.approx(amplitude, rel=1e-12)
    assert m3.holds is holds
    assert m3.ratio == pytest.approx(50.0 / amplitude, rel=1e-12)
    # no uncertainty on joints 1 and 2: nothing is required there
    assert got[0].required == pytest.approx(0.0, abs=1e-9)
    assert got[0].holds


def test_asmc_nn_is_judged_on_the_networks_residual() -> None:
    res = _run("asmc-nn", 80.0)
    got = margins.margins(res, window=(0.2, 0.5))
    mask = (res.t >= 0.2 - 1e-12) & (res.t <= 0.5 + 1e-12)
    assert res.delta is not None
    for j, m in enumerate(got):
        resid = res.delta[mask, j] - res.diag[f"tau_nn{j + 1}"][mask]
        assert m.required == pytest.approx(np.max(np.abs(resid)), rel=1e-12)
        assert m.holds is bool(m.required < 50.0)


def test_stsmc_levant_conditions_hold_for_a_constant_perturbation() -> None:
    # constant Δ on an exact model: ρ = Δ/M̂ has ρ̇ = 0 on joints 2, 3 (constant M̂_22, M̂_33), and
    # on joint 1 Δ = 0; so C = 0 and both conditions hold with any positive gains
    res = _run("stsmc", 30.0)
    got = margins.margins(res)
    assert len(got) == 6
    for m in got:
        assert m.holds, m
    alpha3 = ct.control.make("stsmc").gains.k2[2] / mass_diag_s(ARM.pack(), 0.6)[2]
    assert got[4].available == pytest.approx(alpha3, rel=1e-12)
    assert got[4].required == pytest.approx(0.0, abs=1e-6)


def test_stsmc_needs_rate_bound_computed_from_the_recorded_delta() -> None:
    arm = ct.CylindricalArm(m3=30.0)  # plant heavier than the nominal model on joint 3
    res = ct.simulate(arm, ct.control.make("stsmc"), ct.reference.Sinusoid(
        amplitude=(0.3, 0.1, 0.1), frequency=1.0, offset=(0.0, 0.4, 0.6)), 1.0,
        nominal=ARM)
    got = margins.margins(res)
    assert res.delta is not None
    mh = np.array([mass_diag_s(ARM.pack(), float(x3)) for x3 in res.q[:, 2]])
    rho = res.delta / mh
    c = np.max(np.abs(np.diff(rho, axis=0) / np.diff(res.t)[:, None]), axis=0)
    k1, k2 = np.array(ct.control.make("stsmc").gains.k1), np.array(
        ct.control.make("stsmc").gains.k2)
    mmax = mh.max(axis=0)
    for j in range(3):
        rate, twist = got[2 * j], got[2 * j + 1]
        alpha, lam = k2[j] / mmax[j], k1[j] / mmax[j]
        assert rate.required == pytest.approx(c[j], rel=1e-12)
        assert rate.holds is bool(alpha > c[j])
        need = math.sqrt(4 * c[j] * (alpha + c[j]) / (alpha - c[j])) if alpha > c[j] else math.inf
        assert twist.required == pytest.approx(need, rel=1e-12)
        assert twist.holds is bool(alpha > c[j] and lam >= need)


def test_mass_diag_of_a_window_is_the_compiled_formula_per_sample() -> None:
    """margins' M̂_jj over a window, on the whole column at once, equals the compiled
    mass_diag_s called at each sample, bit for bit."""
    arm = ct.CylindricalArm(m3=30.0)
    res = ct.simulate(arm, ct.control.make("stsmc"), ct.reference.Sinusoid(
        amplitude=(0.3, 0.1, 0.1), frequency=1.0, offset=(0.0, 0.4, 0.6)), 1.0, nominal=ARM)
    mask = (res.t >= 0.25) & (res.t <= 0.75)
    want = np.array([mass_diag_s(ARM.pack(), float(x3)) for x3 in res.q[mask, 2]])
    got = margins._mass_diag(res, mask)
    assert got.shape == want.shape == (int(mask.sum()), 3)
    np.testing.assert_array_equal(got, want)


def test_printed_laws_cannot_meet_the_condition_and_others_state_none() -> None:
    got = margins.margins(_run("smc-paper", 1.0))
    assert all(not m.holds and m.available < 0 for m in got)
    assert margins.margins(_run("pid", 30.0)) == []


def test_adaptive_gain_is_checked_pointwise() -> None:
    res = _run("asmc-gain", 30.0)
    got = margins.margins(res)
    k3 = res.diag["K3"]
    assert got[2].available == pytest.approx(float(np.min(k3)), rel=1e-12)
    assert got[2].holds is bool(np.all(k3 > 30.0 - 1e-9))


def test_bad_windows_are_named() -> None:
    res = _run("smc", 30.0)
    with pytest.raises(ValueError, match=r"window: need t_start < t_end"):
        margins.margins(res, window=(0.4, 0.1))
    # the metrics' window rule (cyltrack.metrics.window_mask): the samples they score
    with pytest.raises(ValueError, match=r"window: \(2\.0, 3\.0\) holds 0 sample"):
        margins.margins(res, window=(2.0, 3.0))
    with pytest.raises(ValueError, match="need at least 2"):
        margins.margins(res, window=(0.1, 0.1 + 1e-4))


def test_frame_has_the_columns_and_extra_constants() -> None:
    df = margins.frame(margins.margins(_run("smc", 30.0)), scenario="x")
    assert list(df.columns) == ["scenario", *margins.COLUMNS]
    assert (df.scenario == "x").all() and len(df) == 3
