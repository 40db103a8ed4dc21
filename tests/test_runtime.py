"""The step runtime: replaying a simulate run step by step gives its torques bit for bit, for every
law; snapshots restart bumplessly; update() is ros2_control-shaped; no allocation per call."""

from __future__ import annotations

import tracemalloc
import warnings

import numpy as np
import pytest

import cyltrack as ct
from cyltrack.control import REGISTRY
from cyltrack.runtime import PeriodWarning, Runtime, Snapshot

ARM = ct.CylindricalArm()
REF = ct.reference.Sinusoid(amplitude=(0.5, 0.1, 0.1), frequency=1.0, offset=(0.0, 0.4, 0.6))


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_replaying_a_run_gives_its_torques_bit_for_bit(name: str) -> None:
    ctrl = ct.control.make(name)
    heavier = ct.CylindricalArm(m3=30.0, viscous=(1.0, 10.0, 10.0))  # the law has work to do
    res = ct.simulate(heavier, ctrl, REF, 1.0, nominal=ARM, saturation="arm",
                      q0=(0.05, 0.42, 0.58))
    rt = Runtime(ctrl, nominal=ARM, tau_limit="arm", reference=REF, duration=1.0)
    n = res.t.shape[0] - 1  # the last row repeats the last torque (no law call there)
    assert n > 10, "the run should not stop at once"
    for k in range(n):
        tau = rt.step(res.t[k], res.q[k], res.qd[k], res.q_d[k], res.qd_d[k], res.qdd_d[k])
        np.testing.assert_array_equal(rt.tau_cmd, res.tau_cmd[k], err_msg=f"{name}, step {k}")
        np.testing.assert_array_equal(tau, res.tau[k], err_msg=f"{name}, step {k}")
        for d, val in rt.diag.items():
            assert val == res.diag[d][k] or (np.isnan(val) and np.isnan(res.diag[d][k]))


def test_a_snapshot_restarts_where_it_stopped() -> None:
    ctrl = ct.control.make("asmc-nn")
    res = ct.simulate(ct.CylindricalArm(m3=30.0), ctrl, REF, 0.6, nominal=ARM)
    a = Runtime(ctrl, nominal=ARM, reference=REF, duration=0.6)
    for k in range(300):
        a.step(res.t[k], res.q[k], res.qd[k], res.q_d[k], res.qd_d[k], res.qdd_d[k])
    snap = a.snapshot()
    assert isinstance(snap, Snapshot) and snap.steps == 300 and snap.t == res.t[299]
    b = Runtime(ctrl, nominal=ARM, reference=REF, duration=0.6)
    b.restore(snap)
    for k in range(300, 600):
        ta = a.step(res.t[k], res.q[k], res.qd[k], res.q_d[k], res.qd_d[k], res.qdd_d[k]).copy()
        tb = b.step(res.t[k], res.q[k], res.qd[k], res.q_d[k], res.qd_d[k], res.qdd_d[k])
        np.testing.assert_array_equal(ta, tb)
        np.testing.assert_array_equal(ta, res.tau_cmd[k])
    a.reset()
    assert a.steps == 0 and a.latency().calls == 0
    with pytest.raises(ValueError, match="asmc-nn"):
        Runtime(ct.control.make("smc"), nominal=ARM).restore(snap)
    # the same law and state shape, other centres (no reference: the hypercube's) or gains:
    # the weights would run on a network they were not learned on
    for other in (Runtime(ctrl, nominal=ARM),
                  Runtime(ct.control.make("asmc-nn", kd=(400.0, 900.0, 600.0)), nominal=ARM,
                          reference=REF, duration=0.6)):
        with pytest.raises(ValueError, match="other gains or constants"):
            other.restore(snap)


def test_update_reads_and_writes_the_interfaces_and_warns_on_the_period() -> None:
    rt = Runtime(ct.control.make("pd-gravity"), nominal=ARM)
    rt.state_interfaces["q"][:] = (0.0, 0.4, 0.6)
    rt.reference_interfaces["q_d"][:] = (0.1, 0.4, 0.6)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rt.update(0.0, 1e-3)
    want = ct.control.make("pd-gravity").gains.kp[0] * 0.1
    assert rt.command_interfaces["tau"][0] == pytest.approx(want, rel=1e-15)
    with pytest.warns(PeriodWarning, match="period 0.002"):
        rt.update(0.002, 2e-3)
    rt.update(0.004, 2e-3)  # warned once, counted every time
    lat = rt.latency()
    assert lat.calls == 3 and lat.period_mismatches == 2
    assert 0 < lat.p50 <= lat.p99 <= lat.max


def test_no_allocation_per_call() -> None:
    rt = Runtime(ct.control.make("asmc-nn"), nominal=ARM, history=10)
    q, qd, r = np.array([0.0, 0.4, 0.6]), np.zeros(3), np.array([0.01, 0.41, 0.61])
    z = np.zeros(3)
    out = rt.step(0.0, q, qd, r, z, z)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for k in range(1, 2001):
        assert rt.step(k * 1e-3, q, qd, r, z, z) is out  # the same buffer every call
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    grown = sum(s.size_diff for s in after.compare_to(before, "filename") if s.size_diff > 0)
    assert grown < 4096, grown  # tracemalloc's own bookkeeping, not 2000 calls' worth


def test_bad_arguments_are_named() -> None:
    with pytest.raises(ValueError, match="controller"):
        Runtime("smc")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="tau_limit"):
        Runtime(ct.control.make("smc"), tau_limit="max")
    with pytest.raises(ValueError, match="dt"):
        Runtime(ct.control.make("smc"), dt=0.0)
    with pytest.raises(ValueError, match="history"):
        Runtime(ct.control.make("smc"), history=0)


def test_the_udp_bridge_example_closes_the_loop() -> None:
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "udp_bridge.py"
    spec = importlib.util.spec_from_file_location("udp_bridge", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    log = mod.main(0.3)
    # the same closed loop as simulate's: the law over the link, the arm integrated by RK4 with
    # the torque held (the arm side's RK4 is numpy's, so agreement is to rounding, not bits)
    res = ct.simulate(ARM, ct.control.make("smc"), REF, 0.3, saturation="arm")
    np.testing.assert_allclose(log["q"], res.q[:300], rtol=0, atol=1e-9)
    np.testing.assert_allclose(log["tau"], res.tau[:300], rtol=1e-9, atol=1e-6)
