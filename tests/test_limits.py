"""Joint limits: bad input, joint-limit events, end stops, divergence bounds derived from the
limits, the joint that broke named, and per-plant limits in a batch.

Reference values are closed forms: with θ̇1 = 0 the arm's joints decouple (C = 0), so a
constant force F on the prismatic joint 3 (no gravity there, no friction) gives the parabola
q3(t) = q3(0) + F t² / (2 m33), which RK4 integrates exactly (a polynomial of degree 2); joint 2
carries gravity, so a carriage whose actuator cannot hold it falls as q2(0) − g' t² / 2. An end
stop is a linear spring-damper, whose rest penetration under F is F / k.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import cyltrack as ct
from cyltrack import scenarios
from cyltrack.cli import app
from cyltrack.reference import Constant, Sinusoid
from cyltrack.sim import Step, simulate
from cyltrack.sim.batch import result_metrics, simulate_batch
from cyltrack.sim.engine import end_stop_force
from cyltrack.sim.simulate import prepare
from test_sim_loop import ConstantTorque

ARM = ct.CylindricalArm()
PHYS = Sinusoid(amplitude=(math.pi / 6, 0.15, 0.15), frequency=1.0, offset=(0.0, 0.375, 0.6))
HOME = Constant((0.0, 0.4, 0.6))
DT = 1e-3
M33 = ARM.params.m3 + ARM.params.payload
#: τ2 that holds the carriage exactly: G2 = (m2 + m3 + m_p) g, as the plant computes it
HOLD = (ARM.params.m2 + ARM.params.m3 + ARM.params.payload) * ARM.params.g


def _shipped_text(sid: str) -> str:
    source = scenarios.SCENARIOS[sid].source
    assert source is not None
    return (Path(scenarios.__file__).parent.parent / "data" / "scenarios" / source).read_text()


def _physical(tmp_path: Path, extra: str, name: str = "mine.toml") -> Path:
    # top-level keys first (TOML: after a [table] header a key belongs to the table)
    f = tmp_path / name
    f.write_text(extra + _shipped_text("physical/constant@1").replace("q0 = [0.0, 0.1, 0.35]\n",
                                                                      ""))
    return f


# --------------------------------------------------------------------------------------------
# 1. bad input: q0 or the reference outside the joint limits


def test_q0_outside_the_limits_names_key_and_joint(tmp_path: Path) -> None:
    f = _physical(tmp_path, "q0 = [10.0, 5.0, -3.0]\n")
    with pytest.raises(scenarios.ScenarioError) as info:
        scenarios.load(f)
    err = info.value
    assert err.key == "q0"
    assert "joint 1 (θ1)" in err.constraint and "got 10" in err.constraint
    assert "[-3.14159, 3.14159] rad" in err.constraint


def test_q0_outside_exits_2_in_the_cli(tmp_path: Path) -> None:
    f = _physical(tmp_path, "q0 = [0.0, 0.3, 0.95]\n", "far.toml")
    out = tmp_path / "o"
    res = CliRunner().invoke(app, ["run", str(f), "--out", str(out)])
    assert res.exit_code == 2, res.output
    text = " ".join(res.output.split())
    assert "far.toml: q0: joint 3 (q3) outside the plant's joint limits [0.3, 0.9] m" in text
    assert not out.exists()


def test_reference_outside_the_limits_names_joint_and_time(tmp_path: Path) -> None:
    body = _shipped_text("physical/sinusoid@1")
    # q2 = 0.375 + 0.4 sin(2πt) passes q_max = 0.7 first at sin = 0.8125
    f = tmp_path / "tall.toml"
    f.write_text(body.replace("amplitude = [0.5235987755982988, 0.15, 0.15]",
                              "amplitude = [0.5235987755982988, 0.4, 0.15]"))
    assert "0.4, 0.15]" in f.read_text()
    with pytest.raises(scenarios.ScenarioError) as info:
        scenarios.load(f)
    err = info.value
    k = math.ceil(math.asin((0.7 - 0.375) / 0.4) / (2 * math.pi) / DT)
    assert err.key == "reference"
    assert "joint 2 (q2)" in err.constraint and f"t = {k * DT:.6g} s" in err.constraint
    # declared on purpose, it runs
    f.write_text("within_limits = false\n" + f.read_text())
    assert scenarios.load(f).reference is not None


def test_the_paper_scenarios_run_beyond_the_limits_as_printed() -> None:
    sc = scenarios.get("paper/constant@1")
    assert sc.reference.sample(np.zeros(1))[0][0, 2] > ARM.params.q_max[2]


# --------------------------------------------------------------------------------------------
# 2. joint-limit events against closed forms


def test_a_constant_push_through_the_limit_is_an_event_at_the_closed_form_time() -> None:
    F, T = -100.0, 0.5
    res = simulate(ARM, ConstantTorque(tau=(0.0, HOLD, F)), HOME, T, q0=(0.0, 0.4, 0.6))
    t = res.t
    q3 = 0.6 + F * t**2 / (2 * M33)                    # exact for RK4
    np.testing.assert_allclose(res.q[:, 2], q3, rtol=0, atol=1e-12)
    t_cross = math.sqrt(2 * (0.6 - 0.3) * M33 / -F)
    k = math.floor(t_cross / DT) + 1                   # the first sample strictly below 0.3
    assert res.divergence is None
    (ev,) = res.limit_events
    assert ev.joint == 3
    assert ev.time == pytest.approx(k * DT, abs=1e-12)
    assert ev.depth == pytest.approx(0.3 - q3[-1], abs=1e-12)
    assert ev.fraction == pytest.approx((t.size - k) / t.size, abs=1e-15)
    m = res.metrics()
    assert m["limit_depth"][2] == ev.depth and m["limit_fraction"][2] == ev.fraction
    assert m["limit_depth"][0] == 0.0 and m["limit_fraction"][1] == 0.0
    # over a window that ends before the crossing: nothing
    assert res.metrics(window=(0.0, 0.9 * t_cross))["limit_fraction"][2] == 0.0


def test_a_heavy_carriage_falls_below_its_stroke_under_the_arms_limits() -> None:
    """1e6 kg links, saturation "arm": |τ2| ≤ 1000 N cannot hold m_z g ≈ 2e7 N, so q2 falls as
    q2(0) − g' t²/2 with g' within g ± 1000 N / m_z: flagged as a joint-limit event, then as a
    divergence once a whole stroke below (q2 < 0.05 − 0.65 m)."""
    heavy = ct.CylindricalArm(ARM.params.replace(m1=1e6, m2=1e6, m3=1e6))
    res = simulate(heavy, ct.control.make("smc"), PHYS, 1.0, nominal=ARM, saturation="arm")
    mz = 2e6
    g_lo, g_hi = 9.8 - 1000 / mz, 9.8 + 1000 / mz
    q20 = 0.375

    def first_below(level: float, g: float) -> float:
        return (math.floor(math.sqrt(2 * (q20 - level) / g) / DT) + 1) * DT

    (ev,) = res.limit_events
    assert ev.joint == 2
    assert first_below(0.05, g_hi) <= ev.time <= first_below(0.05, g_lo)
    assert res.divergence is not None
    assert (res.divergence.joint, res.divergence.reason) == (2, "q beyond its bound")
    assert first_below(-0.6, g_hi) <= res.divergence.time <= first_below(-0.6, g_lo)
    t_last = res.t[-1]
    assert 0.05 - (q20 - g_lo * t_last**2 / 2) <= ev.depth <= 0.05 - (q20 - g_hi * t_last**2 / 2)
    assert ev.fraction == pytest.approx((res.t.size - round(ev.time / DT)) / res.t.size)


def test_end_stop_force_is_one_sided() -> None:
    lo, hi, k, c = 0.3, 0.9, 1e5, 1e3
    assert end_stop_force(0.5, 1.0, lo, hi, k, c) == 0.0
    assert end_stop_force(0.91, 0.0, lo, hi, k, c) == pytest.approx(-k * 0.01)
    assert end_stop_force(0.29, -1.0, lo, hi, k, c) == pytest.approx(k * 0.01 + c)
    # leaving the stop fast: the damper would pull, the stop does not
    assert end_stop_force(0.2999, 10.0, lo, hi, k, c) == 0.0


def test_an_end_stop_holds_the_arm_at_the_closed_form_penetration() -> None:
    """A constant F into q3's lower stop (stiffness k, damping 2√(k m33): critical): the arm
    comes to rest at q_min − |F| / k, and every sample from the crossing on is an event."""
    F, k = -200.0, 2e5
    c = 2 * math.sqrt(k * M33)
    stopped = ct.CylindricalArm(ARM.params.replace(stop_stiffness=(0.0, 0.0, k),
                                                   stop_damping=(0.0, 0.0, c)))
    res = simulate(stopped, ConstantTorque(tau=(0.0, HOLD, F)), HOME, 1.0, q0=(0.0, 0.4, 0.6))
    assert res.divergence is None
    assert res.q[-1, 2] == pytest.approx(0.3 + F / k, abs=1e-9)
    assert abs(res.qd[-1, 2]) < 1e-6
    (ev,) = res.limit_events
    t_cross = math.sqrt(2 * 0.3 * M33 / -F)                  # free flight until the stop
    assert ev.time == pytest.approx((math.floor(t_cross / DT) + 1) * DT, abs=1e-12)
    # in contact, m x'' + c x' + k x = |F| (x the penetration, x(0) = 0, x'(0) = v), critically
    # damped: x = δ + (−δ + B t) e^{−ωt}, δ = |F|/k, B = v − ωδ; deepest where x' = 0, at
    # t* = v / (ω B). The engine's depth is the largest sampled one, and the contact starts
    # inside a period (where RK4 meets the force's kink): 0.5 % of it
    w = math.sqrt(k / M33)
    v = -F / M33 * t_cross
    delta = -F / k
    B = v - w * delta
    ts = v / (w * B)
    x_max = delta + (-delta + B * ts) * math.exp(-w * ts)
    assert ev.depth == pytest.approx(x_max, rel=5e-3)
    assert res.config["end_stops"]["stiffness"] == [0.0, 0.0, k]


# --------------------------------------------------------------------------------------------
# 3. divergence bounds derived from the limits; the joint that broke


def test_derived_bounds_of_the_physical_arm() -> None:
    b = prepare(ARM, None, PHYS, 1.0).bounds
    # q3: limits [0.3, 0.9] hold q0 and q_d; widened by 0.6 each side; crossed in 10 ms
    assert b[2] == pytest.approx(-0.3) and b[5] == pytest.approx(1.5)
    assert b[8] == pytest.approx(180.0)
    # θ1: [−π, π] widened to [−3π, 3π]
    assert b[0] == pytest.approx(-3 * math.pi) and b[3] == pytest.approx(3 * math.pi)
    # the command bound of q3: m33 · 180 / 0.01 (no gravity on q3)
    assert b[11] == pytest.approx(M33 * 180.0 / 0.01)
    # a reference beyond the limits widens the range it is taken over
    wide = prepare(ARM, None, Constant((0.0, 0.4, 3.0)), 1.0).bounds
    assert wide[5] == pytest.approx(3.0 + 2.7)


def test_an_arm_pushed_far_along_its_axis_is_now_flagged() -> None:
    """300 N on q3 for 2 s would carry the arm to ~25 m; under |q| < 1e3 that was no
    divergence. Now it is one when q3 passes 1.5 m (closed form), after a limit event at 0.9."""
    F = 300.0
    res = simulate(ARM, ConstantTorque(tau=(0.0, HOLD, F)), HOME, 2.0, q0=(0.0, 0.4, 0.6))
    assert res.divergence is not None
    assert (res.divergence.joint, res.divergence.reason) == (3, "q beyond its bound")
    t_out = math.sqrt(2 * (1.5 - 0.6) * M33 / F)
    assert res.divergence.time == pytest.approx((math.floor(t_out / DT) + 1) * DT, abs=1e-12)
    (ev,) = res.limit_events
    assert ev.time == pytest.approx(
        (math.floor(math.sqrt(2 * 0.3 * M33 / F) / DT) + 1) * DT, abs=1e-12)


def test_an_overflowing_push_on_joint_3_is_named_joint_3() -> None:
    """A 1e300 N step on joint 3: q3 overflows, and θ1's arithmetic meets its inf (M11 = inf):
    the joint named is the one driven, 3, not the first non-finite in index order."""
    res = simulate(ARM, ct.control.make("smc"), PHYS, 1.0, nominal=ARM,
                   disturbance=Step(joint=3, amplitude=1e300, onset=0.5))
    assert res.divergence is not None
    assert res.divergence.joint == 3
    assert res.divergence.time == pytest.approx(0.501)
    res_b = simulate_batch([ARM, ARM], ct.control.make("smc"), PHYS, 1.0, nominal=ARM,
                           disturbance=Step(joint=3, amplitude=1e300, onset=0.5))
    assert [d.joint for _, d in res_b.divergences] == [3, 3]


# --------------------------------------------------------------------------------------------
# 4. a batch: every plant's own limits, as its single rollout


def test_batch_runs_each_plant_with_its_own_limits_bit_for_bit() -> None:
    p = ARM.params
    plants = [ARM,
              ct.CylindricalArm(p.replace(tau_max=(100.0, 300.0, 300.0))),   # cannot hold q2
              ct.CylindricalArm(p.replace(tau_max=(100.0, 1000.0, 5.0))),
              ct.CylindricalArm(p.replace(q_min=(-math.pi, 0.05, 0.55))),     # a tighter stroke
              ct.CylindricalArm(p.replace(tau_max=(100.0, 300.0, 300.0),
                                          stop_stiffness=(0.0, 1e6, 0.0),
                                          stop_damping=(0.0, 1e4, 0.0)))]
    ctrl = ct.control.make("smc")
    batch = simulate_batch(plants, ctrl, PHYS, 2.0, save="both", nominal=ARM, saturation="arm")
    singles = [simulate(pl, ctrl, PHYS, 2.0, nominal=ARM, saturation="arm") for pl in plants]
    assert batch.metrics is not None
    for i, res in enumerate(singles):
        b = batch.result(i)
        assert b.divergence == res.divergence
        for name in ("q", "qd", "tau", "tau_cmd"):
            np.testing.assert_array_equal(getattr(b, name), getattr(res, name))
        assert b.limit_events == res.limit_events
        assert batch.limit_events(i) == res.limit_events
        assert b.config["saturation"] == res.config["saturation"]
        if res.divergence is None:
            np.testing.assert_array_equal(batch.metrics[i], result_metrics(res))
    # the limits differ, and so do the runs: plant 1 sags through q2's stroke, plant 4's stop
    # holds it, plant 2 saturates on q3, plant 3 leaves its tighter stroke
    assert np.max(np.abs(singles[2].tau[:, 2])) == 5.0
    assert [ev.joint for ev in singles[3].limit_events] == [3]
    assert singles[0].limit_events == ()
    assert 2 in [ev.joint for ev in singles[1].limit_events]
    assert singles[4].divergence is None and singles[1].divergence is not None
    frame = batch.to_frame()
    row = frame[(frame.rollout == 3) & (frame.joint == 3)].iloc[0]
    assert row.limit_time == singles[3].limit_events[0].time
    assert row.limit_fraction == singles[3].limit_events[0].fraction


# --------------------------------------------------------------------------------------------
# 5. the mismatch scenario with the arm's actuators


def test_mismatch_2_is_saturated_and_mismatch_1_is_kept() -> None:
    new, old = scenarios.get("physical/mismatch@2"), scenarios.get("physical/mismatch@1")
    assert scenarios.get("physical/mismatch").id == "physical/mismatch@2"
    assert new.saturation == "arm" and old.saturation is None
    assert new.plant == old.plant and new.duration == old.duration
