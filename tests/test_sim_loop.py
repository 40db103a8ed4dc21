"""The closed loop of :mod:`cyltrack.sim`: integrator order, zero-order hold, analytic joints,
determinism, divergence, and the pure-Python (``NUMBA_DISABLE_JIT=1``) path.

Every reference value comes from outside the simulator: scipy's DOP853 integrating the same
piecewise-constant-input ODE, closed forms of the double integrator, and the exact discretisation
of a linear system under a zero-order hold (``scipy.signal.cont2discrete``).

The zero-order-hold discretisation used below (Franklin, Powell & Workman, *Digital Control of
Dynamic Systems*, 3rd ed., 1998, §4.3.3): for ẋ = A x + B u with u held over [t_k, t_k + Δ),

    x_{k+1} = Φ x_k + Γ u_k,   Φ = e^{AΔ},   Γ = ∫₀^Δ e^{As} ds B.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.signal import cont2discrete

import cyltrack as ct
from cyltrack.control.abi import compile_law
from cyltrack.control.base import Controller, Gains
from cyltrack.control.pd_gravity import PDGravity
from cyltrack.model.params import P_G, P_M2, P_M3, P_MP
from cyltrack.reference import Constant, Sinusoid
from cyltrack.sim import (
    BandLimitedNoise,
    DivergenceError,
    MeasurementNoise,
    Result,
    Step,
    simulate,
)
from cyltrack.sim.engine import CACHE_LINE, aligned_rows
from cyltrack.sim.simulate import prepare, run_prepared

ARRAYS = ("t", "q", "qd", "q_d", "qd_d", "qdd_d", "tau", "tau_cmd", "d")

# --------------------------------------------------------------------------------------------
# test laws, written as a user would (module docstring of cyltrack.control.abi)


@dataclass(frozen=True)
class ClockGains(Gains):
    """τ3(t) = amp·sin(omega·t) + bias [N]; joint 1 free (τ1 = 0), joint 2 held by gravity."""

    amp: float = 5.0
    omega: float = 7.0
    bias: float = 1.0


#: how many call times the clock law can record (state = [count, t_0, t_1, …])
CLOCK_CAPACITY = 1000


@compile_law
def clock_law(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    for lane in range(q.shape[1]):
        c = int(state[lane, 0])
        if 1 + c < state.shape[1]:
            state[lane, 1 + c] = t
        state[lane, 0] = c + 1.0
        tau_out[0, lane] = 0.0
        tau_out[1, lane] = (model[P_M2] + model[P_M3] + model[P_MP]) * model[P_G]
        tau_out[2, lane] = gains[0] * math.sin(gains[1] * t) + gains[2]
        diag[0, lane] = c


class Clock(Controller):
    """Records each call's time and count; commands a time-varying force on joint 3."""

    name = "test-clock"
    gains_type = ClockGains
    law = staticmethod(clock_law)
    diag_names = ("count",)

    def initial_state(self, model: ct.ArmParameters, dt: float) -> np.ndarray:
        return np.zeros(1 + CLOCK_CAPACITY)


@dataclass(frozen=True)
class AntiPDGains(Gains):
    """τ2 = −kp (q2,d − q2) + Ĝ2: positive position feedback on joint 2 (unstable)."""

    kp: float = 2000.0


@compile_law
def anti_pd_law(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    g2 = (model[P_M2] + model[P_M3] + model[P_MP]) * model[P_G]
    for lane in range(q.shape[1]):
        tau_out[0, lane] = 0.0
        tau_out[1, lane] = -gains[0] * (q_d[1] - q[1, lane]) + g2
        tau_out[2, lane] = 0.0


class AntiPD(Controller):
    name = "test-anti-pd"
    gains_type = AntiPDGains
    law = staticmethod(anti_pd_law)


@dataclass(frozen=True)
class NaNAtGains(Gains):
    """PD + gravity until t_nan, then NaN on joint ``joint`` (1-3)."""

    t_nan: float = 0.25
    joint: float = 3.0


@compile_law
def nan_at_law(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    for lane in range(q.shape[1]):
        for j in range(3):
            tau_out[j, lane] = 100.0 * (q_d[j] - q[j, lane]) - 20.0 * qd[j, lane]
        tau_out[1, lane] += (model[P_M2] + model[P_M3] + model[P_MP]) * model[P_G]
        if t >= gains[0]:
            tau_out[int(gains[1]) - 1, lane] = math.nan
        diag[0, lane] = t


class NaNAt(Controller):
    name = "test-nan-at"
    gains_type = NaNAtGains
    law = staticmethod(nan_at_law)
    diag_names = ("t_seen",)


@dataclass(frozen=True)
class ConstantTorqueGains(Gains):
    tau: tuple[float, float, float] = (0.0, 0.0, 0.0)


@compile_law
def constant_torque_law(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    for lane in range(q.shape[1]):
        for j in range(3):
            tau_out[j, lane] = gains[j]


class ConstantTorque(Controller):
    name = "test-constant-torque"
    gains_type = ConstantTorqueGains
    law = staticmethod(constant_torque_law)


# --------------------------------------------------------------------------------------------
# helpers


def _state_end(res: Result) -> np.ndarray:
    return np.concatenate([res.q[-1], res.qd[-1]])


def _dop853_piecewise(plant: ct.CylindricalArm, res: Result, tol: float) -> np.ndarray:
    """Integrate M q̈ + C q̇ + G + F = τ_k + d_k period by period (τ_k, d_k held), DOP853."""

    def rhs(_t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return np.concatenate([x[3:], plant.forward_dynamics(x[:3], x[3:], u)])

    x = np.concatenate([res.q[0], res.qd[0]])
    u_all = res.tau + res.d
    for k in range(res.t.shape[0] - 1):
        sol = solve_ivp(rhs, (res.t[k], res.t[k + 1]), x, method="DOP853", rtol=tol, atol=tol,
                        args=(u_all[k],))
        assert sol.success
        x = sol.y[:, -1]
    return x


def _zoh_pd_matrix(mass: float, kp: float, kd: float, dt: float) -> np.ndarray:
    """Closed-loop transition of x = (e, ė) for m ë = −(kp e + kd ė) sampled and held at dt.

    e = q_d − q with q_d constant, so m q̈ = u − m g + Ĝ = u (exact gravity) gives ë = −u/m:
    A = [[0, 1], [0, 0]], B = [0, −1/m]ᵀ, u_k = K x_k, K = [kp, kd]; x_{k+1} = (Φ + Γ K) x_k.
    """
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [-1.0 / mass]])
    Phi, Gamma, *_ = cont2discrete((A, B, np.eye(2), np.zeros((2, 1))), dt, method="zoh")
    return Phi + Gamma @ np.array([[kp, kd]])


# --------------------------------------------------------------------------------------------
# 1. RK4 is fourth order in h = dt/substeps, against DOP853 on the same held-input ODE


def test_rk4_observed_order_is_four(record_figure: Callable[[str, float], None]) -> None:
    # viscous friction makes every joint's held-input ODE non-polynomial (RK4 would be exact on
    # the frictionless prismatic joints); a 1 rad swing of θ1 makes the Coriolis/centripetal
    # coupling matter
    plant = ct.CylindricalArm(viscous=(2.0, 40.0, 30.0))
    ref = Sinusoid((1.0, 0.15, 0.15), 1.0, offset=(0.0, 0.375, 0.6))
    dt = 0.01
    errs = []
    for substeps in (1, 2, 4, 8):
        res = simulate(plant, PDGravity(), ref, 1.0, dt_control=dt, substeps=substeps,
                       nominal=ct.CylindricalArm(), q0=(0.2, 0.3, 0.5))
        assert not res.diverged
        exact = _dop853_piecewise(plant, res, 1e-13)
        errs.append(float(np.linalg.norm(_state_end(res) - exact) / np.linalg.norm(exact)))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    orders = np.log2(ratios)
    for i, p in enumerate(orders):
        record_figure(f"rk4 observed order, substeps {2**i}->{2**(i + 1)} (dt=10 ms)", p)
    assert np.all((orders > 3.7) & (orders < 4.3)), (errs, orders)
    # the error itself: C h^4 with C ~ 2e-2 s^-4 relative here
    assert errs[0] < 1e-5
    assert errs[-1] < 1e-9


def test_rk4_converged_level_at_default_period(record_figure: Callable[[str, float],
                                                                       None]) -> None:
    plant = ct.CylindricalArm(viscous=(2.0, 40.0, 30.0))
    ref = Sinusoid((1.0, 0.15, 0.15), 1.0, offset=(0.0, 0.375, 0.6))
    res = simulate(plant, PDGravity(), ref, 0.3, dt_control=1e-3, substeps=8,
                   nominal=ct.CylindricalArm(), q0=(0.2, 0.3, 0.5))
    exact = _dop853_piecewise(plant, res, 1e-13)
    rel = float(np.linalg.norm(_state_end(res) - exact) / np.linalg.norm(exact))
    record_figure("rk4 substeps=8, dt=1 ms: relative error vs DOP853", rel)
    assert rel <= 1e-10


# --------------------------------------------------------------------------------------------
# 2. zero-order hold: one law call per period at t_k = k·dt, torque held over the period


def _free_joint3_plant() -> ct.CylindricalArm:
    return ct.CylindricalArm()  # frictionless by default; θ̇1 = 0 keeps joint 3 uncoupled


@pytest.mark.parametrize("substeps", [1, 3])
def test_law_called_once_per_period_at_grid_times(substeps: int) -> None:
    n, dt = 50, 0.01
    ctrl = Clock()
    plant = _free_joint3_plant()
    res = simulate(plant, ctrl, Constant((0.0, 0.4, 0.6)), n * dt, dt_control=dt,
                   substeps=substeps)
    # the law's own record of its calls is in diag["count"] (k on the call at t_k)
    assert res.t.shape == (n + 1,)
    np.testing.assert_array_equal(res.diag["count"][:n], np.arange(n))
    # the last sample t_n repeats the last command (and the last diag)
    assert res.diag["count"][n] == n - 1
    np.testing.assert_array_equal(res.tau[n], res.tau[n - 1])
    np.testing.assert_array_equal(res.tau_cmd[n], res.tau_cmd[n - 1])
    # t_k = k·dt exactly, and τ_cmd[k] = τ(t_k)
    np.testing.assert_array_equal(res.t, np.arange(n + 1) * dt)
    g = ctrl.gains
    expected = g.amp * np.sin(g.omega * res.t[:n]) + g.bias
    np.testing.assert_allclose(res.tau_cmd[:n, 2], expected, rtol=0, atol=1e-14)


def test_law_state_persists_and_counts_calls(monkeypatch: pytest.MonkeyPatch) -> None:
    """The law's state array records exactly n calls at k·dt (run through ``prepare``), and it
    starts on a cache line."""
    n, dt = 40, 0.005
    ctrl = Clock()
    plant = _free_joint3_plant()
    prep = prepare(plant, ctrl, Constant((0.0, 0.4, 0.6)), n * dt, dt_control=dt)
    # run_prepared copies initial_state into an array of aligned_state: keep a handle on that
    seen: list[np.ndarray] = []
    module = sys.modules["cyltrack.sim.simulate"]  # cyltrack.sim.simulate is the function there
    real = module.aligned_state

    def spy(cols: int) -> np.ndarray:
        a = real(cols)
        seen.append(a)
        return a

    monkeypatch.setattr(module, "aligned_state", spy)
    run_prepared(plant, ctrl, plant, prep)
    (state,) = seen
    assert state.shape == (1, ctrl.initial_state(plant.params, dt).shape[0])
    assert state.ctypes.data % CACHE_LINE == 0
    assert state[0, 0] == n
    np.testing.assert_array_equal(state[0, 1:n + 1], np.arange(n) * dt)
    assert np.all(state[0, n + 1:] == 0.0)


@pytest.mark.parametrize("rows, cols", [(1, 1), (1, 7), (32, 896), (3, 13)])
def test_aligned_rows_start_on_a_cache_line(rows: int, cols: int) -> None:
    for _ in range(8):  # allocations land on varying offsets; every one is realigned
        a = aligned_rows(rows, cols)
        assert a.shape == (rows, cols) and a.flags.c_contiguous
        assert a.ctypes.data % CACHE_LINE == 0
        if cols % 8 == 0:
            assert all(a[r].ctypes.data % CACHE_LINE == 0 for r in range(rows))


@pytest.mark.parametrize("cols", [1, 7, 896, 13])
def test_a_single_rollouts_state_starts_on_a_cache_line(cols: int) -> None:
    module = sys.modules["cyltrack.sim.simulate"]
    for _ in range(8):
        a = module.aligned_state(cols)
        assert a.shape == (1, cols) and a.flags.c_contiguous and a.flags.writeable
        assert a.ctypes.data % CACHE_LINE == 0


def test_zoh_torque_is_held_constant_over_each_period() -> None:
    """Joint 3 with θ̇1 = 0 and no friction is m3 q̈3 = τ3: the exact sum of held pushes.

    With u_k held over [t_k, t_k + Δ):

        v_{k+1} = v_k + u_k Δ/m,   x_{k+1} = x_k + v_k Δ + u_k Δ²/(2m).
    """
    n, dt = 50, 0.01
    plant = _free_joint3_plant()
    ctrl = Clock()
    q0 = np.array([0.3, 0.4, 0.6])
    qd0 = np.array([0.0, 0.0, 0.05])
    res = simulate(plant, ctrl, Constant(q0), n * dt, dt_control=dt, q0=q0, qd0=qd0)
    m = plant.params.m3
    g = ctrl.gains
    u = g.amp * np.sin(g.omega * np.arange(n) * dt) + g.bias
    x, v = np.empty(n + 1), np.empty(n + 1)
    x[0], v[0] = q0[2], qd0[2]
    for k in range(n):
        x[k + 1] = x[k] + v[k] * dt + u[k] * dt**2 / (2 * m)
        v[k + 1] = v[k] + u[k] * dt / m
    np.testing.assert_allclose(res.q[:, 2], x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.qd[:, 2], v, rtol=0, atol=1e-12)
    # θ1 and q2 do not move (τ1 = 0 at rest, τ2 = exact gravity)
    np.testing.assert_array_equal(res.q[:, :2], np.tile(q0[:2], (n + 1, 1)))
    # the test discriminates: had τ3(t) been applied continuously (no hold), q3(t_n) would be
    # x0 + v0 T + (1/m) ∫₀ᵀ (T − s) τ3(s) ds, far from the held result
    T, w = n * dt, g.omega
    cont = (q0[2] + qd0[2] * T + (g.bias * T**2 / 2 + g.amp * (T / w - math.sin(w * T) / w**2))
            / m)
    assert abs(cont - res.q[-1, 2]) > 1e-5


# --------------------------------------------------------------------------------------------
# 3. a decoupled PD joint against the exact discretisation of its linear dynamics


@pytest.mark.parametrize("payload", [0.0, 0.7])
def test_pd_gravity_prismatic_joints_match_exact_zoh_solution(payload: float) -> None:
    arm = ct.CylindricalArm(payload=payload)
    ctrl = PDGravity()
    kp, kd = ctrl.gains.kp, ctrl.gains.kd
    dt, n = 2e-3, 500
    target = np.array([0.5, 0.5, 0.75])
    q0 = np.array([0.5, 0.1, 0.35])     # θ1 starts at its (constant) reference: it stays there
    res = simulate(arm, ctrl, Constant(target), n * dt, dt_control=dt, q0=q0)
    p = arm.params
    masses = {1: p.m2 + p.m3 + p.payload, 2: p.m3 + p.payload}
    for j, m in masses.items():
        F = _zoh_pd_matrix(m, kp[j], kd[j], dt)
        x = np.empty((n + 1, 2))
        x[0] = (target[j] - q0[j], 0.0)
        for k in range(n):
            x[k + 1] = F @ x[k]
        np.testing.assert_allclose(res.e[:, j], x[:, 0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(-res.qd[:, j], x[:, 1], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(res.q[:, 0], q0[0])


def test_pd_gravity_zoh_gap_to_continuous_solution_is_first_order() -> None:
    """Against the continuous m ë + kd ė + kp e = 0, the held loop is off by O(Δ)."""
    arm = ct.CylindricalArm()
    ctrl = PDGravity()
    kp, kd = ctrl.gains.kp[1], ctrl.gains.kd[1]
    m = arm.params.m2 + arm.params.m3
    target = np.array([0.0, 0.5, 0.6])
    q0 = np.array([0.0, 0.2, 0.6])
    Ac = np.array([[0.0, 1.0], [-kp / m, -kd / m]])
    t_fine = np.linspace(0.0, 0.5, 501)
    x_cont = np.array([expm(Ac * t) @ np.array([0.3, 0.0]) for t in t_fine])
    edot_max = float(np.max(np.abs(x_cont[:, 1])))
    gaps = []
    for dt in (2e-3, 1e-3, 5e-4):
        res = simulate(arm, ctrl, Constant(target), 0.5, dt_control=dt, q0=q0)
        e_cont = np.array([(expm(Ac * t) @ np.array([0.3, 0.0]))[0] for t in res.t])
        gaps.append(float(np.max(np.abs(res.e[:, 1] - e_cont))))
        # a hold acts about like a delay of Δ/2 (Franklin, Powell & Workman §4.3), so the gap
        # is about (Δ/2)·max|ė|; allow a factor 2
        assert gaps[-1] < dt * edot_max, (dt, gaps[-1], dt / 2 * edot_max)
    ratios = np.array(gaps[:-1]) / np.array(gaps[1:])
    assert np.all((ratios > 1.8) & (ratios < 2.2)), (gaps, ratios)


# --------------------------------------------------------------------------------------------
# 4. determinism


def _noisy_run(seed: int | None, with_noise: bool = True) -> Result:
    return simulate(ct.CylindricalArm(), PDGravity(),
                    Sinusoid((math.pi / 6, 0.15, 0.15), 1.0, offset=(0.0, 0.375, 0.6)), 0.5,
                    disturbance=[BandLimitedNoise(3, std=20.0, bandwidth=15.0),
                                 BandLimitedNoise(1, std=2.0, bandwidth=5.0, onset=0.1)],
                    noise=MeasurementNoise(q_std=(1e-3, 1e-3, 1e-3), qd_std=(1e-2, 1e-2, 1e-2))
                    if with_noise else None, seed=seed)


def test_same_seed_is_bit_identical_different_seed_differs() -> None:
    a, b, c = _noisy_run(7), _noisy_run(7), _noisy_run(8)
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in ("q", "qd", "tau", "tau_cmd", "d"):
        assert not np.array_equal(getattr(a, name), getattr(c, name)), name
    assert a.config["seed"] == 7


def test_disturbance_stream_independent_of_measurement_noise() -> None:
    """SeedSequence(seed).spawn(2): adding measurement noise leaves the disturbance draw alone."""
    np.testing.assert_array_equal(_noisy_run(7).d, _noisy_run(7, with_noise=False).d)


# --------------------------------------------------------------------------------------------
# 5. divergence: flagged with time, joint and reason; truncated; or raised


def _assert_clean(res: Result, rows: int) -> None:
    for name in ARRAYS:
        arr = getattr(res, name)
        assert arr.shape[0] == rows, name
        assert np.all(np.isfinite(arr)), name
    for name, arr in res.diag.items():
        assert arr.shape[0] == rows and np.all(np.isfinite(arr)), name


def _anti_pd_first_exceed(q_lo: float, q_hi: float, qd_max: float, dt: float,
                          n: int) -> tuple[int, str]:
    """First k at which q2_k leaves [q_lo, q_hi] or |q̇2_k| exceeds qd_max, and which, by the
    exact ZOH recursion of m ë = +kp e (the anti-PD law) in x = (e, ė), q2 = 0.2 − e."""
    arm = ct.CylindricalArm()
    F = _zoh_pd_matrix(arm.params.m2 + arm.params.m3, -AntiPDGains().kp, 0.0, dt)
    x = np.array([0.1, 0.0])
    for k in range(n + 1):
        if not q_lo <= 0.2 - x[0] <= q_hi:
            return k, "q"
        if abs(x[1]) > qd_max:
            return k, "qd"
        x = F @ x
    raise AssertionError("no crossing within the horizon")


#: q2's default divergence bounds for q0 = 0.1 m and q_d = 0.2 m, by the rule of
#: ``divergence_bounds``: the joint limits [0.05, 0.70] m (which hold q0 and q_d) widened by
#: their width 0.65 m each side, and the speed that crosses those 1.95 m in 10 ms
Q2_DEFAULT = (0.05 - 0.65, 0.70 + 0.65, 3 * 0.65 / 0.01)


@pytest.mark.parametrize(("bounds", "limits", "kind", "reason"), [
    ({"q": 5.0}, (-5.0, 5.0, Q2_DEFAULT[2]), "q", "q beyond its bound"),
    (None, Q2_DEFAULT, "q", "q beyond its bound"),
    ({"qd": 2.0}, (Q2_DEFAULT[0], Q2_DEFAULT[1], 2.0), "qd", "|qd| beyond its bound"),
])
def test_unstable_law_flagged_at_bound_crossing(bounds: dict[str, float] | None,
                                                 limits: tuple[float, float, float], kind: str,
                                                 reason: str) -> None:
    dt, duration = 1e-3, 3.0
    n = round(duration / dt)
    k, which = _anti_pd_first_exceed(*limits, dt, n)
    assert which == kind
    res = simulate(ct.CylindricalArm(), AntiPD(), Constant((0.0, 0.2, 0.6)), duration,
                   q0=(0.0, 0.1, 0.6), bounds=bounds)
    assert res.diverged
    assert res.divergence is not None
    assert res.divergence.joint == 2
    assert res.divergence.reason == reason
    assert res.divergence.time == pytest.approx(k * dt, abs=1e-12)
    _assert_clean(res, k)
    # everything recorded is still inside the bounds
    assert np.all((res.q[:, 1] >= limits[0]) & (res.q[:, 1] <= limits[1]))
    assert np.max(np.abs(res.qd[:, 1])) <= limits[2]
    with pytest.raises(DivergenceError) as info:
        simulate(ct.CylindricalArm(), AntiPD(), Constant((0.0, 0.2, 0.6)), duration,
                 q0=(0.0, 0.1, 0.6), bounds=bounds, on_divergence="raise")
    err = info.value
    assert (err.time, err.joint, err.reason) == (res.divergence.time, 2, reason)
    assert err.info == res.divergence
    assert "joint 2" in str(err)


@pytest.mark.parametrize(("t_nan", "joint"), [(0.25, 3), (0.1234, 1), (0.0, 2)])
def test_nan_command_flagged_at_its_time(t_nan: float, joint: int) -> None:
    dt = 1e-3
    k = math.ceil(t_nan / dt - 1e-9)
    res = simulate(ct.CylindricalArm(), NaNAt(t_nan=t_nan, joint=float(joint)),
                   Constant((0.3, 0.4, 0.6)), 0.5, q0=(0.0, 0.3, 0.5))
    assert res.divergence is not None
    assert res.divergence.time == pytest.approx(k * dt, abs=1e-12)
    assert res.divergence.joint == joint
    assert res.divergence.reason == "non-finite torque command"
    _assert_clean(res, k)
    if k > 0:
        np.testing.assert_array_equal(res.diag["t_seen"], np.arange(k) * dt)


def test_torque_command_beyond_bound() -> None:
    res = simulate(ct.CylindricalArm(), PDGravity(), Constant((0.0, 0.4, 0.6)), 0.1,
                   bounds={"tau": 300.0})
    # Ĝ2 = (m2 + m3) g ≈ 356 N > 300 N from the first sample on
    assert res.divergence is not None
    assert (res.divergence.time, res.divergence.joint) == (0.0, 2)
    assert res.divergence.reason == "|tau| command beyond its bound"
    _assert_clean(res, 0)


def test_overflowing_state_flagged_non_finite() -> None:
    huge = {"q": 1e308, "qd": 1e308, "tau": 1e308}
    res = simulate(ct.CylindricalArm(), ConstantTorque(tau=(1e200, 0.0, 0.0)),
                   Constant((0.0, 0.4, 0.6)), 0.01, bounds=huge)
    # one period of 1e200 N·m gives θ̇1 ~ 1e197 rad/s, whose centripetal term overflows
    assert res.divergence is not None
    assert res.divergence.reason == "non-finite state"
    assert res.divergence.time == pytest.approx(1e-3)
    _assert_clean(res, 1)


def test_divergence_saved_in_config(tmp_path: Path) -> None:
    res = simulate(ct.CylindricalArm(), AntiPD(), Constant((0.0, 0.2, 0.6)), 3.0,
                   q0=(0.0, 0.1, 0.6), bounds={"q": 5.0})
    res.save(tmp_path)
    meta = json.loads((tmp_path / "config.json").read_text())
    assert res.divergence is not None
    assert meta["divergence"] == {"time": res.divergence.time, "joint": 2,
                                  "reason": "q beyond its bound"}


# --------------------------------------------------------------------------------------------
# 9. the same loop in plain Python (NUMBA_DISABLE_JIT=1)

_NOJIT_SCRIPT = """
import sys, numpy as np, cyltrack as ct
from cyltrack.control.pd_gravity import PDGravity
from cyltrack.reference import Sinusoid
from cyltrack.sim import Step, simulate
import numba
assert numba.config.DISABLE_JIT
res = simulate(ct.CylindricalArm(viscous=(1.0, 10.0, 5.0)), PDGravity(),
               Sinusoid((1.0, 0.15, 0.15), 1.0, offset=(0.0, 0.375, 0.6)), 0.2, substeps=2,
               q0=(0.2, 0.3, 0.5), disturbance=Step(3, 25.0, onset=0.05))
np.savez(sys.argv[1], q=res.q, qd=res.qd, tau=res.tau, tau_cmd=res.tau_cmd, d=res.d)
"""


def test_pure_python_loop_agrees_with_compiled(tmp_path: Path,
                                               record_figure: Callable[[str, float],
                                                                       None]) -> None:
    out = tmp_path / "nojit.npz"
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    subprocess.run([sys.executable, "-c", _NOJIT_SCRIPT, str(out)], check=True, env=env,
                   timeout=120)
    py = np.load(out)
    res = simulate(ct.CylindricalArm(viscous=(1.0, 10.0, 5.0)), PDGravity(),
                   Sinusoid((1.0, 0.15, 0.15), 1.0, offset=(0.0, 0.375, 0.6)), 0.2, substeps=2,
                   q0=(0.2, 0.3, 0.5), disturbance=Step(3, 25.0, onset=0.05))
    worst = 0.0
    for name in ("q", "qd", "tau", "tau_cmd"):
        a, b = getattr(res, name), py[name]
        scale = np.max(np.abs(b), axis=0)
        worst = max(worst, float(np.max(np.abs(a - b) / scale)))
    np.testing.assert_array_equal(res.d, py["d"])
    record_figure("jit vs NUMBA_DISABLE_JIT, max relative difference (q, qd, tau)", worst)
    assert worst <= 1e-12
