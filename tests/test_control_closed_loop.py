"""The controllers in closed loop with the arm: Lyapunov decrease, sliding dynamics, the printed
laws' divergence (docs: *Audit*, §2), what the network learns under model mismatch, bounded weights,
and every registered law on the physical set-point.

Reference values come from outside the simulator: the closed forms of the docs' *Corrections*, §1
(written out here), the exact zero-order-hold recursion of the decoupled prismatic joint (a
double integrator with a piecewise-constant input, which RK4 integrates exactly), scipy's DOP853
on the continuous-time loop, and the numbers the docs' *Audit*, §2, states.

Sign conventions: e = q_d − q, s = ė + λe, and with the nominal model's τ_m
(:mod:`cyltrack.control.sliding`) the plant obeys M ṡ + C s = −(τ − τ_m) + Δ with

    Δ = (M − M̂) q̈_r + (C − Ĉ)(q, q̇) q̇_r + (G − Ĝ) + (F − F̂)(q̇),  q̇_r = q̇_d + λe,  q̈_r = q̈_d + λė,

the torque the nominal model misses, which τ_NN of ASMC-NN should learn.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cyltrack.cli.reproduce import AUDIT_BOUNDS
from cyltrack.control import make, names
from cyltrack.control.regressor import regressor
from cyltrack.model import CylindricalArm
from cyltrack.model.params import ArmParameters
from cyltrack.reference import Constant, Sinusoid
from cyltrack.sim import Result, Sine, simulate
from cyltrack.sim.simulate import prepare

Record = Callable[[str, float], None]

ARM = CylindricalArm()
P = ARM.params
LAM = 10.0  # the default λ of every sliding law

#: the paper's literal set-point, from rest at 0 (docs: *Choices*, §1)
PAPER_TARGET = np.array([math.pi / 3, math.pi / 2, math.pi])
PAPER_SETPOINT = Constant(PAPER_TARGET)
#: the same step within the arm's limits
PHYSICAL_SETPOINT = Constant((math.pi / 3, 0.5, 0.75))
PHYSICAL_HOME = (0.0, 0.1, 0.35)
#: the sinusoid within the limits
PHYSICAL_SINE = Sinusoid(amplitude=(math.pi / 6, 0.15, 0.15), frequency=1.0,
                         offset=(0.0, 0.375, 0.6))
#: the true arm of the mismatch case: masses and I3 30 % heavier, friction the model lacks
MISMATCH = CylindricalArm(m1=1.3 * P.m1, m2=1.3 * P.m2, m3=1.3 * P.m3, I3=1.3 * P.I3,
                          viscous=(5.0, 40.0, 40.0), coulomb=(2.0, 20.0, 20.0))

PRINTED = ("smc-paper", "asmc-nn-paper")
#: the continuous-time law sampled as it stands, the paper's ratio switch evaluated at s_k: what
#: sections 2, 4 and 5 measured (the implicit step is tested in test_discrete.py)
EXPLICIT = {"switch": "ratio", "discretisation": "explicit"}


# --------------------------------------------------------------------------------------------
# closed forms of the docs' *Corrections*, §1, vectorised over samples (rows)


def mass_diag(p: ArmParameters, q: np.ndarray) -> np.ndarray:
    """diag M(q) for each row of q: (J0 + m3 (q3 − c3)², m2 + m3, m3)."""
    j0 = 0.5 * p.m1 * p.l1**2 + 0.5 * p.m2 * p.l1**2 + p.I3
    n = q.shape[0]
    return np.stack([j0 + p.m3 * (q[:, 2] - p.c3) ** 2, np.full(n, p.m2 + p.m3),
                     np.full(n, p.m3)], axis=1)


def coriolis_times(p: ArmParameters, q: np.ndarray, qd: np.ndarray,
                   v: np.ndarray) -> np.ndarray:
    """C(q, q̇) v = h (q̇3 v1 + θ̇1 v3, 0, −θ̇1 v1), h = m3 (q3 − c3)."""
    h = p.m3 * (q[:, 2] - p.c3)
    return np.stack([h * (qd[:, 2] * v[:, 0] + qd[:, 0] * v[:, 2]), np.zeros(q.shape[0]),
                     -h * qd[:, 0] * v[:, 0]], axis=1)


def gravity(p: ArmParameters) -> np.ndarray:
    return np.array([0.0, (p.m2 + p.m3) * p.g, 0.0])


def friction(p: ArmParameters, qd: np.ndarray) -> np.ndarray:
    return np.asarray(p.viscous) * qd + np.asarray(p.coulomb) * np.tanh(qd / p.v_coulomb)


def surface(res: Result) -> np.ndarray:
    """s1..s3 as the law reported them, one row per control period (the last, repeated sample
    dropped)."""
    return np.stack([res.diag[f"s{j}"] for j in (1, 2, 3)], axis=1)[:-1]


def lyapunov(res: Result) -> np.ndarray:
    """V_k = ½ s_kᵀ M(q_k) s_k on the control grid."""
    return 0.5 * np.sum(mass_diag(P, res.q[:-1]) * surface(res) ** 2, axis=1)


def increases(V: np.ndarray) -> np.ndarray:
    """Indices k where V[k+1] > V[k]·(1 + 1e-9) + 1e-12 (more than float round-off)."""
    return np.flatnonzero(V[1:] > V[:-1] * (1.0 + 1e-9) + 1e-12)


# --------------------------------------------------------------------------------------------
# 2. smc on the exact model, the paper's set-point


def test_smc_lyapunov_decreases_in_continuous_time() -> None:
    """Evaluated continuously (scipy DOP853, no zero-order hold), the corrected law makes
    V = ½ sᵀMs non-increasing to round-off at every one of 2001 samples over 1 s: the
    Lyapunov argument of the docs' *Corrections*, §2, holds for the law as implemented. (The
    plain hold: the midpoint one extrapolates from the law's previous call, which here is the
    integrator's previous stage, not a period ago.)"""
    ctrl = make("smc", **EXPLICIT, hold="sample")
    gains, model = ctrl.law_gains(), ARM.pack().copy()
    state = ctrl.initial_state(P, 1e-3).reshape(1, -1)  # one lane
    zero = np.zeros(3)
    tau, diag = np.zeros((3, 1)), np.zeros((3, 1))

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        q, qd = x[:3].reshape(3, 1).copy(), x[3:].reshape(3, 1).copy()
        ctrl.law(t, 1e-3, q, qd, PAPER_TARGET.copy(), zero, zero, gains, model, state, tau, diag)
        return np.concatenate([x[3:], ARM.forward_dynamics(x[:3], x[3:], tau[:, 0])])

    t = np.linspace(0.0, 1.0, 2001)
    sol = solve_ivp(rhs, (0.0, 1.0), np.zeros(6), method="DOP853", rtol=1e-11, atol=1e-13,
                    t_eval=t)
    assert sol.status == 0
    q, qd = sol.y[:3].T, sol.y[3:].T
    s = -qd + LAM * (PAPER_TARGET - q)
    V = 0.5 * np.sum(mass_diag(P, q) * s**2, axis=1)
    assert increases(V).size == 0
    assert V[-1] < 1e-20 * V[0]


def test_smc_lyapunov_under_zero_order_hold(record_figure: Record) -> None:
    """The sampled loop (law every dt, torque held, RK4) keeps V non-increasing to round-off
    through the reaching phase and the first ten decades of sliding; below that the hold makes
    V rise a little, to a floor that shrinks at least like dt².

    Measured: dt = 1 ms, the first rise at t = 0.446 s with V/V0 = 1.9e-11 (joint 1, driven
    through C13 s3 while θ1 still moves), floor max V/V0 = 6.2e-11; dt = 0.1 ms: first rise at
    t = 0.526 s, V/V0 = 3.9e-14, floor 1.4e-13 (435 × lower). Substeps do not change it: the
    rise comes from holding τ over the period, not from the integrator.
    """
    floors = {}
    for dt in (1e-3, 1e-4):
        res = simulate(ARM, make("smc", **EXPLICIT, hold="sample"), PAPER_SETPOINT, 1.0,
                       q0=np.zeros(3), dt_control=dt)
        assert not res.diverged
        V = lyapunov(res)
        bad = increases(V)
        assert bad.size > 0                     # the hold does make V rise (measured, above)
        first = int(bad[0])
        assert V[first] < 1e-10 * V[0]          # ... only after ten decades of decrease
        floors[dt] = float(V[first:].max() / V[0])
        record_figure(f"smc ZOH: first V rise, t (dt={dt:g})", float(res.t[first]))
        record_figure(f"smc ZOH: V floor / V0 (dt={dt:g})", floors[dt])
    assert floors[1e-3] < 1e-10
    assert floors[1e-3] / floors[1e-4] > 100.0  # at least O(dt²)


def test_smc_lyapunov_under_the_midpoint_hold() -> None:
    """The same sampled loop with the model torque held at its midpoint extrapolation
    (``hold="midpoint"``, the default): what made V rise above, the model torque's drift within
    the hold, is cancelled to first order, and V does not rise above round-off at either period
    (measured: no rise at dt = 1 ms nor 0.1 ms; V falls below 1e-10 V0 within the second)."""
    for dt in (1e-3, 1e-4):
        res = simulate(ARM, make("smc", **EXPLICIT, hold="midpoint"), PAPER_SETPOINT, 1.0,
                       q0=np.zeros(3), dt_control=dt)
        assert not res.diverged
        V = lyapunov(res)
        assert increases(V).size == 0
        assert V[-1] < 1e-10 * V[0]


def test_smc_lyapunov_substeps_do_not_remove_the_rise() -> None:
    """10 RK4 substeps per period move the first rise of V by at most 2 periods."""
    ctrl = make("smc", **EXPLICIT, hold="sample")  # the hold that makes V rise (above)
    base = simulate(ARM, ctrl, PAPER_SETPOINT, 1.0, q0=np.zeros(3))
    sub = simulate(ARM, ctrl, PAPER_SETPOINT, 1.0, q0=np.zeros(3), substeps=10)
    k0, k1 = int(increases(lyapunov(base))[0]), int(increases(lyapunov(sub))[0])
    assert abs(k0 - k1) <= 2


def _prismatic_zoh_recursion(dt: float, n: int, a: float, hold: str) -> np.ndarray:
    """s2 of joint 2 under the hold, by hand. With k = 0, an exact model and q̈_d = q̇_d = 0,
    the model torque is τ_m,k = m_z λ ė_k + m_z g and the law commands τ_m,k + K_D s_k
    (``sample``) or τ_m,k + ½(τ_m,k − τ_m,k−1) + K_D s_k (``midpoint``, from the second period)
    over [t_k, t_k+1); so ë = −(λ ė_k [+ ½ λ (ė_k − ė_k−1)] + a s_k), a = K_D/m_z, is constant
    in the period: e and ė advance as a double integrator."""
    e, ed = PAPER_TARGET[1], 0.0
    out = np.empty(n)
    prev = None
    for k in range(n):
        out[k] = ed + LAM * e
        acc = -(LAM * ed + a * out[k])
        if hold == "midpoint" and prev is not None:
            acc -= 0.5 * LAM * (ed - prev)
        prev = ed
        e, ed = e + dt * ed + 0.5 * dt * dt * acc, ed + dt * acc
    return out


@pytest.mark.parametrize("hold", ["sample", "midpoint"])
def test_smc_prismatic_joint_follows_the_sliding_dynamics(hold: str,
                                                          record_figure: Record) -> None:
    """With k = 0 the closed loop is M ṡ + C s = −K_D s; joint 2 (constant mass, no Coriolis)
    gives s2(t) = s2(0) exp(−K_D t / (m2 + m3)). The simulated s2 equals the exact hold
    recursion to round-off, and the continuous solution to O(dt): the error halves with dt."""
    kd2 = 1000.0
    a = kd2 / (P.m2 + P.m3)
    errs = {}
    for dt in (1e-3, 5e-4):
        res = simulate(ARM, make("smc", k=(0.0, 0.0, 0.0), kd=(500.0, kd2, 700.0),
                                 **EXPLICIT, hold=hold),
                       PAPER_SETPOINT, 1.0, q0=np.zeros(3), dt_control=dt)
        s2 = surface(res)[:, 1]
        t = res.t[:-1]
        s20 = LAM * PAPER_TARGET[1]
        np.testing.assert_allclose(s2, _prismatic_zoh_recursion(dt, t.size, a, hold),
                                   rtol=1e-10, atol=1e-12 * s20)
        errs[dt] = float(np.max(np.abs(s2 - s20 * np.exp(-a * t))) / s20)
        record_figure(f"smc k=0, {hold} hold: max |s2 - s2(0)exp(-at)|/s2(0) (dt={dt:g})",
                      errs[dt])
    assert errs[1e-3] < a * 1e-3                # O(dt) with a constant below a
    assert 1.8 < errs[1e-3] / errs[5e-4] < 2.2  # first order in dt


def test_smc_error_decays_as_exp_minus_lambda_t_on_the_surface() -> None:
    """On the surface ė = −λe + s. Once |s| ≤ r λ|e| for the next 0.3 s (r = 5e-3; under the
    hold s settles to a fixed small fraction of λe, measured 2.2e-3, 3.2e-4, 2.2e-4), the error
    is e(t1) e^{−λ(t − t1)} within a factor e^{±rλ(t − t1)}: 1.5 % over the window, every joint,
    reached before 0.5 s; and e never changes sign (no overshoot)."""
    r, span = 5e-3, 0.3
    res = simulate(ARM, make("smc", **EXPLICIT), PAPER_SETPOINT, 1.0, q0=np.zeros(3))
    s, e, t = surface(res), res.e[:-1], res.t[:-1]
    n = round(span / 1e-3)
    for j in range(3):
        on = np.abs(s[:, j]) <= r * LAM * np.abs(e[:, j])
        k1 = next(k for k in range(t.size - n) if on[k:k + n + 1].all())
        assert t[k1] < 0.5
        w = slice(k1, k1 + n + 1)
        pred = e[k1, j] * np.exp(-LAM * (t[w] - t[k1]))
        np.testing.assert_allclose(e[w, j], pred, rtol=math.expm1(r * LAM * span))
        assert np.all(e[:, j] > 0)


# --------------------------------------------------------------------------------------------
# 3. the printed laws diverge


@pytest.mark.parametrize("name", PRINTED)
def test_printed_laws_diverge_on_the_paper_setpoint(name: str, record_figure: Record) -> None:
    """The docs' *Audit*, §2: from q(0) = 0 toward (π/3, π/2, π) the error after 5 s is
    (2.49, 18.75, 35.35) — the printed sign is positive feedback on s."""
    # bounds wide enough to watch them run away for 5 s (the audit's, cyltrack audit)
    res = simulate(ARM, make(name), PAPER_SETPOINT, 5.0, q0=np.zeros(3), bounds=AUDIT_BOUNDS)
    assert res.t[-1] == pytest.approx(5.0)
    # under the bounds derived from the arm's limits the same run stops at the first sample
    # where this trajectory leaves them, on that joint
    b = prepare(ARM, None, PAPER_SETPOINT, 5.0, q0=np.zeros(3)).bounds
    out = ((res.q < b[0:3]) | (res.q > b[3:6]) | (np.abs(res.qd) > b[6:9]))
    k = int(np.argmax(out.any(axis=1)))
    stopped = simulate(ARM, make(name), PAPER_SETPOINT, 5.0, q0=np.zeros(3))
    assert stopped.divergence is not None
    assert stopped.divergence.time == pytest.approx(res.t[k], abs=1e-12)
    assert stopped.divergence.joint == int(np.argmax(out[k])) + 1
    record_figure(f"{name}: stopped by the derived bounds at t (s)", stopped.divergence.time)
    e5 = res.e[-1]
    assert abs(e5[2]) > 10.0
    np.testing.assert_allclose(e5, [2.49, 18.75, 35.35], rtol=0.01)
    assert np.all(np.abs(e5) > np.abs(res.e[0]))   # every joint is further away than at t = 0
    for j in range(3):
        record_figure(f"{name}: e{j + 1}(5 s)", float(e5[j]))
    if name == "asmc-nn-paper":
        # s(0) = λ e(0) = (10.5, 15.7, 31.4) puts x far from every centre: φ ~ e^-70, so the
        # network never acts and the printed ASMC-NN is the printed SMC on this run
        record_figure("asmc-nn-paper: max W_norm over 5 s", float(res.diag["W_norm"].max()))
        ref = simulate(ARM, make("smc-paper"), PAPER_SETPOINT, 5.0, q0=np.zeros(3),
                       bounds=AUDIT_BOUNDS)
        np.testing.assert_allclose(res.e, ref.e, rtol=1e-9, atol=1e-9)


# --------------------------------------------------------------------------------------------
# 4. model mismatch: what the network earns and what it learns


@pytest.fixture(scope="module")
def mismatch_runs() -> tuple[Result, Result]:
    """asmc-nn and the same law with Γ = 0, on the heavier, rubbing arm, 20 s of the sinusoid;
    the SMC part explicit with the ratio switch, as the figures below were measured (with the
    default implicit sign step the network's RMSE gain is (5.3, 106, 42) and corr(τ_NN, Δ) is
    0.962 and 0.959 on joints 1 and 2: the step itself rejects part of Δ)."""
    runs = tuple(simulate(MISMATCH, make("asmc-nn", **EXPLICIT, **kw), PHYSICAL_SINE, 20.0,
                          nominal=ARM)
                 for kw in ({}, {"gamma": (0.0, 0.0, 0.0)}))
    for r in runs:
        assert not r.diverged
    return runs  # type: ignore[return-value]


def test_asmc_nn_beats_the_same_law_without_network(mismatch_runs: tuple[Result, Result],
                                                    record_figure: Record) -> None:
    """RMSE over the last 10 s, ratio without/with the network ≥ 2 on every joint
    (measured ≈ (8.5, 72, 25))."""
    with_nn, without = mismatch_runs
    r1 = with_nn.metrics(window=(10.0, 20.0))["rmse"]
    r0 = without.metrics(window=(10.0, 20.0))["rmse"]
    ratio = r0 / r1
    for j in range(3):
        record_figure(f"mismatch: RMSE(gamma=0)/RMSE(asmc-nn), joint {j + 1}", float(ratio[j]))
    assert np.all(ratio >= 2.0)


def lumped_uncertainty(res: Result, plant: ArmParameters, model: ArmParameters) -> np.ndarray:
    """Δ = (M − M̂) q̈_r + (C − Ĉ)(q, q̇) q̇_r + (G − Ĝ) + (F − F̂)(q̇) along the run (module
    docstring), from the recorded q, q̇ and the analytic reference."""
    q, qd = res.q, res.qd
    qr_d = res.qd_d + LAM * res.e
    qr_dd = res.qdd_d + LAM * (res.qd_d - qd)
    return ((mass_diag(plant, q) - mass_diag(model, q)) * qr_dd
            + coriolis_times(plant, q, qd, qr_d) - coriolis_times(model, q, qd, qr_d)
            + gravity(plant) - gravity(model) + friction(plant, qd) - friction(model, qd))


def test_tau_nn_learns_the_lumped_uncertainty(mismatch_runs: tuple[Result, Result],
                                              record_figure: Record) -> None:
    """Over the last 10 s τ_NN tracks Δ: Pearson ρ > 0.9 on joint 1 and > 0.98 on joints 2, 3
    (measured 0.988, 0.992, 0.990), and the network removes at least 75 % of Δ's energy on every
    joint, rms(τ_NN − Δ) < ½ rms(Δ) (measured 0.16, 0.068, 0.14).

    Why these bars: ρ² is the share of Δ's variance a linear fit of τ_NN explains; the
    factor-2 RMSE gain above needs most of Δ cancelled, which ρ > 0.9 (81 %) states. Joint 1's
    bar is lower because its Δ (inertia error × q̈_r, Coulomb steps at the velocity reversals)
    is the least smooth. The numbers are deterministic (fixed centres, fixed run), so the
    margins guard against regressions, not noise. With the default gains τ_NN is almost all the
    bias unit's, a fast adaptive term on s (benchmarks/tune_defaults.py: the features off change
    nothing measurable), which follows Δ as it changes rather than holding a learned map of it.
    """
    res = mismatch_runs[0]
    delta = lumped_uncertainty(res, MISMATCH.params, ARM.params)
    tau_nn = np.stack([res.diag[f"tau_nn{j}"] for j in (1, 2, 3)], axis=1)
    w = (res.t >= 10.0) & (res.t < res.t[-1])   # the last sample repeats the last period
    bars = (0.9, 0.98, 0.98)
    for j in range(3):
        rho = float(np.corrcoef(tau_nn[w, j], delta[w, j])[0, 1])
        resid = float(np.sqrt(np.mean((tau_nn[w, j] - delta[w, j]) ** 2))
                      / np.sqrt(np.mean(delta[w, j] ** 2)))
        record_figure(f"mismatch: corr(tau_nn, Delta), joint {j + 1}", rho)
        record_figure(f"mismatch: rms(tau_nn - Delta)/rms(Delta), joint {j + 1}", resid)
        assert rho > bars[j]
        assert resid < 0.5


def test_lumped_uncertainty_matches_the_plant_and_model_dynamics(
        mismatch_runs: tuple[Result, Result]) -> None:
    """The hand-written Δ against the package's dynamics: inverse_dynamics(q, q̇, q̈_r) uses
    C q̇, not C q̇_r, so the two differ by exactly (C − Ĉ)(q, q̇) s."""
    res = mismatch_runs[0]
    delta = lumped_uncertainty(res, MISMATCH.params, ARM.params)
    qr_dd = res.qdd_d + LAM * (res.qd_d - res.qd)
    s = res.qd_d + LAM * res.e - res.qd
    rows = range(0, res.t.size, 97)
    for k in rows:
        q, qd = res.q[k], res.qd[k]
        via_id = (MISMATCH.inverse_dynamics(q, qd, qr_dd[k])
                  - ARM.inverse_dynamics(q, qd, qr_dd[k]))
        dc = (MISMATCH.coriolis(q, qd) - ARM.coriolis(q, qd)) @ s[k]
        np.testing.assert_allclose(delta[k], via_id + dc, rtol=1e-10, atol=1e-8)


# --------------------------------------------------------------------------------------------
# 5. bounded weights under a persistent disturbance

DISTURBANCE = Sine(joint=3, amplitude=50.0, frequency=0.37)


def _weights_run(**gains: float | str) -> Result:
    res = simulate(MISMATCH, make("asmc-nn", **{**EXPLICIT, **gains}), PHYSICAL_SINE, 60.0,
                   nominal=ARM, disturbance=DISTURBANCE)
    assert not res.diverged
    return res


def _window_max(res: Result, t0: float, t1: float) -> float:
    w = (res.t >= t0) & (res.t < t1)
    return float(res.diag["W_norm"][w].max())


def _e_mod_ceiling(res: Result, **gains: float | str) -> float:
    """(Σ_j B_j²)^½, B_j = s_s,j F/κ, F = max over the run of ‖φ‖ (the features and the bias
    unit, rebuilt from the run by cyltrack.control.regressor): the implicit e-modification keeps
    ‖W_j‖ ≤ B_j at every period from W = 0 (if ‖W_j‖ ≤ B_j, then
    (‖W_j‖ + dt Γ_j ‖φ‖|s_j|)/(1 + dt Γ_j κ|s_j|/s_s,j) ≤ B_j), so ‖W‖_F ≤ this."""
    phi, phi0 = regressor(res, make("asmc-nn", **{**EXPLICIT, **gains}))
    n2 = np.sum(phi**2, axis=1) + (0.0 if phi0 is None else phi0**2)
    g = res.config["controller"]["gains"]
    return float(np.linalg.norm(np.asarray(g["s_s"]) * math.sqrt(n2.max()) / g["kappa"]))


def test_weights_stay_bounded_with_e_modification(record_figure: Record) -> None:
    """60 s of the mismatch case plus d3 = 50 sin(2π·0.37 t) N: with the default e-modification
    ‖W‖_F peaks in the first periods (s(0) ≠ 0: the arm starts at rest on a moving reference)
    and then stays flat — the max over 50-60 s is no larger than over 10-20 s (measured 912 at
    t = 4 ms, then 237.7 … 237.5) — and below the ceiling the e-modification guarantees (1672)."""
    res = _weights_run()
    early, late = _window_max(res, 10.0, 20.0), _window_max(res, 50.0, 60.0)
    record_figure("W_norm e-mod: max over 0-60 s", float(res.diag["W_norm"].max()))
    record_figure("W_norm e-mod: max over 10-20 s", early)
    record_figure("W_norm e-mod: max over 50-60 s", late)
    assert late <= 1.01 * early
    assert res.diag["W_norm"].max() <= _e_mod_ceiling(res) * (1 + 1e-9)
    assert np.all(res.metrics(window=(50.0, 60.0))["max_abs_error"] < 1e-3)


def test_weights_projection_holds_w_max() -> None:
    """Projection onto ‖W‖_F ≤ w_max: the bound holds at every period, and is reached. w_max = 100
    is below the e-mod run's 237, so it binds throughout; the arm still tracks within 1 cm
    (measured 0.48 mrad, 5.5 mm, 4.0 mm over 50-60 s)."""
    res = _weights_run(robust="projection", w_max=100.0)
    W = res.diag["W_norm"]
    assert W.max() <= 100.0 * (1 + 1e-12)
    assert W.max() >= 100.0 * (1 - 1e-9)
    assert np.all(res.metrics(window=(50.0, 60.0))["max_abs_error"] < 1e-2)


def test_weights_without_robust_term_drift(record_figure: Record) -> None:
    """robust = "none" (the bare gradient law) on the same run. Measured: ‖W‖ jumps to 4597 in
    the first 15 ms, then its max per 10 s window creeps up 406 → 518 → 621 → 693 → 763 with no
    divergence in 60 s, where the e-mod run levels at ≈ 237: asserted, that it grows window by
    window and ends above twice the e-mod run's level."""
    res = _weights_run(robust="none")
    windows = [_window_max(res, t0, t0 + 10.0) for t0 in (10.0, 20.0, 30.0, 40.0, 50.0)]
    for t0, wm in zip((10, 20, 30, 40, 50), windows, strict=True):
        record_figure(f"W_norm none: max over {t0}-{t0 + 10} s", wm)
    emod = _weights_run()
    assert all(b > a for a, b in zip(windows, windows[1:], strict=False))
    assert windows[-1] > 2.0 * _window_max(emod, 50.0, 60.0)   # the modification is doing work


# --------------------------------------------------------------------------------------------
# 7. every registered law on the physical set-point


@pytest.mark.parametrize("name", names())
def test_registry_law_runs_the_physical_setpoint(name: str) -> None:
    """0.5 s from home (0, 0.1, 0.35) to (π/3, 0.5, 0.75) with default gains: no divergence;
    every corrected law has cut every joint's error below 20 % of the step (a convergence check,
    not a performance bar: PID is the slowest, at 6.5 %, 9.9 %, 10.5 %), the printed laws have
    increased it on every joint."""
    res = simulate(ARM, make(name), PHYSICAL_SETPOINT, 0.5, q0=PHYSICAL_HOME)
    assert np.all(np.isfinite(res.tau))
    e0, e1 = np.abs(res.e[0]), np.abs(res.e[-1])
    if name in PRINTED:
        # they run away, and the bounds derived from the arm's limits stop them
        assert res.divergence is not None and "beyond its bound" in res.divergence.reason
        assert np.all(e1 > e0)
    else:
        assert not res.diverged
        assert np.all(e1 < 0.2 * e0)


# --------------------------------------------------------------------------------------------
# 8. the paper's claim on the literal set-point


def test_asmc_nn_settles_within_half_a_second(record_figure: Record) -> None:
    """Exact model, (π/3, π/2, π) from rest at 0, 2 s: 2 % settling ≤ 0.5 s and overshoot
    ≤ 1e-3 % on every joint (measured 0.395, 0.435, 0.431 s; 0, 2.0e-6, 2.7e-6 %) — at a peak
    torque of (4871 N·m, 15690 N, 21410 N), 50-70× the physical sinusoid's peak loads."""
    res = simulate(ARM, make("asmc-nn"), PAPER_SETPOINT, 2.0, q0=np.zeros(3))
    assert not res.diverged
    m = res.metrics()
    for j in range(3):
        record_figure(f"asmc-nn literal set-point: settling_time {j + 1} (s)",
                      float(m["settling_time"][j]))
        record_figure(f"asmc-nn literal set-point: overshoot {j + 1} (%)",
                      float(m["overshoot"][j]))
        record_figure(f"asmc-nn literal set-point: peak_tau {j + 1}", float(m["peak_tau"][j]))
    assert np.all(m["settling_time"] <= 0.5)
    assert np.all(m["overshoot"] <= 1e-3)
