"""The sliding laws in discrete time: the sampled-data numbers, the implicit steps against their
defining relations, closed forms of the sampled loop, and the warning before a run.

Reference values are written out here from the model's closed forms (docs: *Corrections*, §1):

    M(q) = diag( J0 + m3 (q3 − c3)² + m_p q3²,  m2 + m3 + m_p,  m3 + m_p ),
    J0 = ½ m1 l1² + ½ m2 l1² + I3,

never from the package's dynamics kernels or its sampled-data helpers; the implicit steps are
checked against the relations that define them, not against a second copy of their formulas.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable

import numpy as np
import pytest

import cyltrack as ct
from cyltrack.control import make
from cyltrack.control.fsmc import implicit_fuzzy_step
from cyltrack.control.fuzzy import FuzzyRuleBase, infer
from cyltrack.control.sampled import (
    SampledDataRecord,
    SampledDataWarning,
    inertia_range,
    pd_matrix,
    pid_matrix,
)
from cyltrack.control.sliding import implicit_feedback, implicit_sign_feedback, implicit_step
from cyltrack.control.stsmc import implicit_twisting_step
from cyltrack.model import CylindricalArm
from cyltrack.model.params import ArmParameters
from cyltrack.reference import Constant, Sinusoid

ARM = CylindricalArm()
P = ARM.params
DT = 1e-3
LAM = 10.0
SINE = Sinusoid(amplitude=(math.pi / 6, 0.15, 0.15), frequency=1.0, offset=(0.0, 0.375, 0.6))
SWITCH_NAMES = ("sign", "ratio", "sat", "tanh")


def j0(p: ArmParameters) -> float:
    return 0.5 * p.m1 * p.l1**2 + 0.5 * p.m2 * p.l1**2 + p.I3


def m11(p: ArmParameters, q3: float) -> float:
    return j0(p) + p.m3 * (q3 - p.c3) ** 2 + p.payload * q3**2


# --------------------------------------------------------------------------------------------
# the sampled-data numbers


def test_smc_number_by_hand_at_the_inertia_minimum() -> None:
    """Explicit SMC with the paper's ratio switch: dt (K_D + K/ε)/min M̂_jj, min M̂11 = J0 at
    q3 = c3 = 0.45 m (inside the box [0.3, 0.9]): 5.2 on θ1 (the review's figure), under 2 on
    the prismatic joints; implicit, x/(1 + x) for ratio and exactly 1 for sign."""
    recs = make("smc", switch="ratio", discretisation="explicit").sampled_data_check(P, DT)
    mz, m3 = P.m2 + P.m3, P.m3
    expected = [DT * (500 + 50 / 0.01) / j0(P), DT * (1000 + 5000) / mz, DT * (700 + 5000) / m3]
    assert [r.joint for r in recs] == [1, 2, 3]
    np.testing.assert_allclose([r.value for r in recs], expected, rtol=1e-13)
    assert round(recs[0].value, 1) == 5.2 and recs[0].exceeded
    assert not recs[1].exceeded and not recs[2].exceeded
    assert all(r.bound == 2.0 and r.law == "smc" for r in recs)
    implicit = make("smc", switch="ratio").sampled_data_check(P, DT)
    np.testing.assert_allclose([r.value for r in implicit], [x / (1 + x) for x in expected],
                               rtol=1e-13)
    assert [r.value for r in make("smc").sampled_data_check(P, DT)] == [1.0, 1.0, 1.0]


def test_the_workspace_minimum_of_m11_with_a_payload_and_a_clipped_box() -> None:
    """With a tip payload the vertex moves to q3* = m3 c3/(m3 + m_p); a box above it clips the
    minimum to its lower end; the maximum is at an end."""
    p = P.replace(payload=2.0)
    vertex = p.m3 * p.c3 / (p.m3 + p.payload)
    rng = inertia_range(p)
    np.testing.assert_allclose(rng[0], [m11(p, vertex), max(m11(p, 0.3), m11(p, 0.9))],
                               rtol=1e-14)
    np.testing.assert_allclose(rng[1:], [[p.m2 + p.m3 + 2.0] * 2, [p.m3 + 2.0] * 2], rtol=1e-15)
    clipped = inertia_range(p, q_min=(-math.pi, 0.05, 0.6), q_max=(math.pi, 0.7, 0.9))
    np.testing.assert_allclose(clipped[0], [m11(p, 0.6), m11(p, 0.9)], rtol=1e-14)
    recs = make("smc", switch="ratio", discretisation="explicit").sampled_data_check(
        p, DT, q_min=(-math.pi, 0.05, 0.6), q_max=(math.pi, 0.7, 0.9))
    assert recs[0].value == pytest.approx(DT * 5500 / m11(p, 0.6), rel=1e-13)


def test_sign_switch_explicitly_has_an_infinite_number_and_k0_none() -> None:
    recs = make("smc", switch="sign", discretisation="explicit").sampled_data_check(P, DT)
    assert all(math.isinf(r.value) and r.exceeded for r in recs)
    recs = make("smc", switch="sign", discretisation="explicit",
                k=(0.0, 0.0, 0.0)).sampled_data_check(P, DT)
    assert recs[1].value == pytest.approx(DT * 1000 / (P.m2 + P.m3), rel=1e-14)


def test_asmc_gain_is_checked_at_its_largest_gain() -> None:
    recs = make("asmc-gain", switch="ratio", discretisation="explicit",
                k_max=(10.0, 20.0, 30.0), k0=(5.0, 5.0, 5.0)).sampled_data_check(P, DT)
    np.testing.assert_allclose([r.value for r in recs],
                               [DT * (500 + 1000) / j0(P), DT * (1000 + 2000) / (P.m2 + P.m3),
                                DT * (700 + 3000) / P.m3], rtol=1e-13)


def test_bad_check_arguments_raise_value_error_naming_them() -> None:
    with pytest.raises(ValueError, match="dt"):
        make("smc").sampled_data_check(P, 0.0)
    with pytest.raises(ValueError, match="dt"):
        make("pid").sampled_data_check(P, math.nan)
    with pytest.raises(ValueError, match="nominal"):
        make("smc").sampled_data_check(ARM, DT)  # type: ignore[arg-type]


@pytest.mark.parametrize("x", [1.9, 2.1])
def test_the_bound_2_is_where_the_sampled_prismatic_loop_turns_unstable(x: float) -> None:
    """Joint 2 with K = 0 and K_D = x M̂22/dt, explicit: over 50 periods |s2| falls below 2 %
    for x = 1.9 and grows more than 100-fold for x = 2.1 (|1 − x|^50 = 0.005 and 117; the
    O(λ dt) drift within a period moves the fast root only to −0.91 and −1.11), and only the
    latter warns, naming joint 2."""
    kd2 = x * (P.m2 + P.m3) / DT
    ctrl = make("smc", k=(0.0, 0.0, 0.0), kd=(500.0, kd2, 700.0), discretisation="explicit")
    ref = Constant((0.0, 0.4, 0.6))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = ct.simulate(ARM, ctrl, ref, 0.05, q0=(0.0, 0.4 - 1e-3, 0.6))
    ours = [w.message for w in caught if isinstance(w.message, SampledDataWarning)]
    s2 = np.abs(res.diag["s2"])
    if x < 2:
        assert not ours
        assert s2[-1] < 0.02 * s2[0]
    else:
        assert len(ours) == 1 and ours[0].record.joint == 2
        assert s2[-1] > 100.0 * s2[0]


@pytest.mark.parametrize("joint", [2, 3])
def test_pd_and_pid_matrices_advance_the_simulated_loop(joint: int) -> None:
    """x_{k+1} = A x_k: the matrices of :mod:`cyltrack.control.sampled`, applied to the
    simulated state, give the next simulated state of a prismatic joint (the others at rest on
    their reference, so no Coriolis term: exactly a double integrator under the hold): PD +
    gravity and PID with its integral and filter."""
    target = np.array([0.0, 0.4, 0.6])
    q0 = target.copy()
    q0[joint - 1] -= 2e-3
    ref = Constant(target)
    m = [0.0, P.m2 + P.m3, P.m3][joint - 1]
    j = joint - 1
    pd = make("pd-gravity")
    res = ct.simulate(ARM, pd, ref, 0.05, q0=q0)
    x = np.stack([res.e[:, j], -res.qd[:, j]], axis=1)
    A = pd_matrix(DT, m, pd.gains.kp[j], pd.gains.kd[j])  # type: ignore[attr-defined]
    np.testing.assert_allclose(x[1:], x[:-1] @ A.T, rtol=1e-9, atol=1e-13)
    pid = make("pid")
    g = pid.gains
    res = ct.simulate(ARM, pid, ref, 0.05, q0=q0)
    e, ed = res.e[:, j], -res.qd[:, j]
    A = pid_matrix(DT, m, g.kp[j], g.ki[j], g.kd[j], g.tf)  # type: ignore[attr-defined]
    state = np.array([e[0], ed[0], 0.0, ed[0]])  # the law's filter starts at ė_0
    for k in range(1, e.size):
        state = A @ state
        assert state[0] == pytest.approx(e[k], rel=1e-9, abs=1e-14)
        assert state[1] == pytest.approx(ed[k], rel=1e-9, abs=1e-13)


# --------------------------------------------------------------------------------------------
# the warning before a run


def _run_caught(ctrl: ct.control.Controller, batch: bool = False) -> tuple[list, object]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if batch:
            out = ct.simulate_batch([ARM, ARM], ctrl, SINE, 0.01, nominal=ARM)
        else:
            out = ct.simulate(ARM, ctrl, SINE, 0.01)
    return [w for w in caught if issubclass(w.category, SampledDataWarning)], out


def test_over_the_bound_warns_naming_law_joint_value_and_bound() -> None:
    ours, res = _run_caught(make("smc", switch="ratio", discretisation="explicit"))
    assert len(ours) == 1
    w = ours[0].message
    rec = w.record
    assert (rec.law, rec.joint, rec.bound) == ("smc", 1, 2.0)
    assert rec.value == pytest.approx(DT * 5500 / j0(P), rel=1e-13)
    text = str(w)
    for part in ("smc", "joint 1", f"{rec.value:.4g}", "bound 2", "dt = 0.001"):
        assert part in text
    assert ours[0].filename == __file__  # attributed to the caller of simulate
    kept = res.config["sampled_data"]  # type: ignore[attr-defined]
    assert [d["joint"] for d in kept] == [1, 2, 3]
    assert [d["exceeded"] for d in kept] == [True, False, False]
    assert kept[0] == {**rec.__dict__, "exceeded": True}


def test_below_the_bound_nothing_is_raised_and_the_records_are_kept() -> None:
    for name in ("smc", "asmc-nn", "asmc-gain", "stsmc", "fsmc", "pid", "ctc", "pd-gravity"):
        ours, res = _run_caught(make(name))
        assert ours == [], name
        kept = res.config["sampled_data"]  # type: ignore[attr-defined]
        assert len(kept) == 3 and not any(d["exceeded"] for d in kept), name


def test_a_batch_warns_too() -> None:
    ours, batch = _run_caught(make("fsmc", discretisation="explicit"), batch=True)
    assert [w.message.record.joint for w in ours] == [1]
    assert batch.config["sampled_data"][0]["law"] == "fsmc"  # type: ignore[attr-defined]


def test_a_record_is_over_when_not_below() -> None:
    assert SampledDataRecord("x", 1, 2.0, 2.0, "").exceeded
    assert SampledDataRecord("x", 1, math.nan, 2.0, "").exceeded
    assert not SampledDataRecord("x", 1, 1.999, 2.0, "").exceeded


# --------------------------------------------------------------------------------------------
# the implicit steps against their defining relations

SW = {
    "ratio": lambda s, eps: s / (eps + abs(s)),
    "sat": lambda s, eps: max(-1.0, min(1.0, s / eps)),
    "tanh": lambda s, eps: math.tanh(s / eps),
}


@pytest.mark.parametrize("compiled", [False, True])
def test_implicit_sign_satisfies_its_inclusion(compiled: bool,
                                               rng: np.random.Generator) -> None:
    """a s⁺ + b σ = s with σ ∈ Sgn(s⁺): σ = sgn s⁺ where s⁺ ≠ 0, |σ| ≤ 1 where s⁺ = 0; and
    s⁺ = 0 exactly inside the band |s| ≤ b, never outside it."""
    fn = implicit_step if compiled else implicit_step.py_func
    inside = outside = 0
    for _ in range(2000):
        a = 1.0 + rng.exponential(0.5)
        b = rng.exponential(1.0)
        s = rng.normal() * rng.choice([0.1, 1.0, 10.0])
        s1, sigma = fn(s, 0.0, 0.01, a, b)
        assert a * s1 + b * sigma == pytest.approx(s, rel=1e-14, abs=1e-15)
        if abs(s) <= b:
            inside += 1
            assert s1 == 0.0 and abs(sigma) <= 1.0
        else:
            outside += 1
            assert s1 != 0.0 and sigma == math.copysign(1.0, s1) and np.sign(s1) == np.sign(s)
    assert inside > 300 and outside > 300
    assert fn(0.0, 0.0, 0.01, 1.5, 0.0) == (0.0, 0.0)  # K = 0: no NaN from 0/0
    assert all(math.isnan(x) for x in fn(math.nan, 0.0, 0.01, 1.5, 0.2))


@pytest.mark.parametrize("name", ["ratio", "sat", "tanh"])
def test_implicit_continuous_switches_solve_their_step(name: str,
                                                       rng: np.random.Generator) -> None:
    """a s⁺ + b sw(s⁺) = s with σ = sw(s⁺), s⁺ of the sign of s and |s⁺| ≤ |s|/a: the switch
    itself, evaluated at the returned s⁺ (not the step's formulas), closes the equation."""
    kind = float(SWITCH_NAMES.index(name))
    for _ in range(2000):
        a = 1.0 + rng.exponential(0.5)
        b = rng.exponential(1.0)
        eps = rng.choice([1e-3, 1e-2, 1.0])
        s = rng.normal() * rng.choice([1e-3, 0.1, 10.0])
        s1, sigma = implicit_step(s, kind, eps, a, b)
        assert sigma == pytest.approx(SW[name](s1, eps), rel=1e-12, abs=1e-15)
        assert a * s1 + b * sigma == pytest.approx(s, rel=1e-12, abs=1e-15 * abs(s) + 1e-300)
        assert np.sign(s1) == np.sign(s) and abs(s1) <= abs(s) / a * (1 + 1e-15)


def test_implicit_smc_torque_by_hand() -> None:
    """Two calls of smc with the implicit sign: τ = τ_m + K_D s⁺ + K σ with σ =
    proj_[−1,1](M̂_jj s/(dt K)) and s⁺ = (s − dt K σ/M̂)/(1 + dt K_D/M̂), M̂ from the closed form
    (on the first call joint 1 inside its band, joints 2, 3 outside); on the second the
    ``midpoint`` hold commands τ_m,2 + ½(τ_m,2 − τ_m,1) in place of τ_m,2."""
    q, qd = np.array([0.4, 0.3, 0.7]), np.array([0.5, -0.2, 0.3])
    q_d = np.array([0.4 + 1e-3, 0.35, 0.65])
    qd_d = np.array([0.5 + 0.005, 0.05, -0.2])
    lam, k = np.array([4.0, 6.0, 8.0]), np.array([30.0, 60.0, 45.0])
    kd = np.array([200.0, 900.0, 650.0])
    def by_hand(q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(τ_m, u = K_D s⁺ + K σ, s) from the closed forms"""
        e, ed = q_d - q, qd_d - qd
        s = ed + lam * e
        M = np.array([m11(P, q[2]), P.m2 + P.m3, P.m3])
        h = P.m3 * (q[2] - P.c3)
        tau_m = M * lam * ed + np.array([h * (qd[2] * (qd_d[0] + lam[0] * e[0])
                                              + qd[0] * (qd_d[2] + lam[2] * e[2])),
                                         (P.m2 + P.m3) * P.g,
                                         -h * qd[0] * (qd_d[0] + lam[0] * e[0])])
        sigma = np.clip(M * s / (DT * k), -1.0, 1.0)
        s1 = (s - DT * k * sigma / M) / (1.0 + DT * kd / M)
        if q is q_a:
            assert abs(sigma[0]) < 1.0 and abs(s1[0]) < 1e-16
            assert np.all(np.abs(sigma[1:]) == 1.0)
        return tau_m, kd * s1 + k * sigma, s

    q_a, qd_a = q, qd
    q_b, qd_b = q + np.array([2e-3, -1e-3, 4e-3]), qd + np.array([0.3, 0.1, -0.2])
    for hold in ("sample", "midpoint"):
        ctrl = make("smc", lam=lam, k=k, kd=kd, hold=hold)
        state = ctrl.initial_state(P, DT).reshape(1, -1).copy()
        taus = []
        for qq, vv in ((q_a, qd_a), (q_b, qd_b)):  # two periods: the second sees the first's τ_m
            tau, diag = np.zeros((3, 1)), np.zeros((3, 1))
            ctrl.law.py_func(0.0, DT, qq.reshape(3, 1).copy(), vv.reshape(3, 1).copy(), q_d,
                             qd_d, np.zeros(3), ctrl.law_gains(), ARM.pack().copy(), state,
                             tau, diag)
            taus.append((tau[:, 0].copy(), diag[:, 0].copy()))
        (tm_a, u_a, s_a), (tm_b, u_b, s_b) = by_hand(q_a, qd_a), by_hand(q_b, qd_b)
        # the first period is held as sampled by both holds (no earlier τ_m)
        np.testing.assert_allclose(taus[0][0], tm_a + u_a, rtol=1e-12)
        np.testing.assert_allclose(taus[0][1], s_a, rtol=1e-12)
        held = tm_b + 0.5 * (tm_b - tm_a) if hold == "midpoint" else tm_b
        np.testing.assert_allclose(taus[1][0], held + u_b, rtol=1e-12)
        np.testing.assert_allclose(taus[1][1], s_b, rtol=1e-12)


@pytest.mark.parametrize("compiled", [False, True])
def test_implicit_super_twisting_satisfies_its_relations(compiled: bool,
                                                         rng: np.random.Generator) -> None:
    """s⁺ = s − μ(K_D s⁺ + k1 |s⁺|^½ σ + v⁺), v⁺ = v + h k2 σ, σ ∈ Sgn(s⁺); s⁺ = 0 exactly
    inside the band |s − μ v| ≤ μ h k2."""
    fn = implicit_twisting_step if compiled else implicit_twisting_step.py_func
    inside = outside = 0
    for _ in range(2000):
        h = rng.choice([1e-4, 1e-3, 1e-2])
        mu = h / rng.uniform(0.5, 40.0)
        kd, k1, k2 = rng.exponential(500.0), rng.exponential(300.0), rng.exponential(5e3)
        s, v = rng.normal() * rng.choice([1e-4, 1e-2, 1.0]), rng.normal() * 50.0
        s1, sigma, v1 = fn(s, v, h, mu, kd, k1, k2)
        assert v1 == pytest.approx(v + h * k2 * sigma, rel=1e-14, abs=1e-12)
        rhs = s - mu * (kd * s1 + k1 * math.sqrt(abs(s1)) * sigma + v1)
        assert s1 == pytest.approx(rhs, rel=1e-10, abs=1e-14 * (abs(s) + mu * abs(v)))
        if abs(s - mu * v) <= mu * h * k2:
            inside += 1
            assert s1 == 0.0 and abs(sigma) <= 1.0
        else:
            outside += 1
            assert s1 != 0.0 and sigma == math.copysign(1.0, s1)
    assert inside > 200 and outside > 200


def test_implicit_fuzzy_step_solves_its_equation(rng: np.random.Generator) -> None:
    """a x + b u_f(x/φ_s, (x − s)/(h φ_ṡ)) = s at the returned x (u_f by the package's
    scikit-fuzzy-checked ``infer``), x between 0 and s, and the returned u_f is u_f(x)."""
    rules = FuzzyRuleBase()
    packed = rules.pack()
    for _ in range(500):
        h = rng.choice([1e-4, 1e-3])
        m = rng.uniform(0.5, 40.0)
        a, b = 1.0 + h * rng.exponential(500.0) / m, h * rng.exponential(100.0) / m
        inv_s, inv_d = 1.0 / rng.uniform(0.01, 0.1), 1.0 / (h * rng.uniform(1.0, 10.0))
        s = rng.normal() * rng.choice([1e-4, 1e-2, 1.0])
        x, u = implicit_fuzzy_step(s, a, b, inv_s, inv_d, packed)
        u_ref = infer(x * inv_s, (x - s) * inv_d, rules)
        assert u == pytest.approx(u_ref, rel=1e-12, abs=1e-15)
        assert a * x + b * u_ref == pytest.approx(s, rel=1e-9, abs=1e-14 * abs(s))
        assert 0.0 <= x / s <= 1.0


# --------------------------------------------------------------------------------------------
# a law with the implicit step converges on a closed form


def _deadbeat_recursion(e0: float, n: int, hold: str) -> tuple[np.ndarray, np.ndarray]:
    """(e_k, s_k) of joint 2 inside the band, by hand. The law is then u_k = m_z s_k/h (the
    deadbeat of the implicit step; the super-twisting's v_{k+1} = m_z s_k/h too) on top of the
    model torque τ_m,k = m_z λ ė_k + m_z g, held as sampled (``sample``) or extrapolated to the
    middle of the period, τ_m,k + ½(τ_m,k − τ_m,k−1) from the second period on (``midpoint``).
    So with an exact model and a set-point ë = −(λ ė_k [+ ½ λ (ė_k − ė_k−1)] + s_k/h), constant
    over the period: e and ė advance as a double integrator (RK4 exact)."""
    e, ed = e0, 0.0
    es, ss = np.empty(n), np.empty(n)
    prev = None
    for k in range(n):
        es[k], ss[k] = e, ed + LAM * e
        acc = -(LAM * ed + ss[k] / DT)
        if hold == "midpoint" and prev is not None:
            acc -= 0.5 * LAM * (ed - prev)
        prev = ed
        e, ed = e + DT * ed + 0.5 * DT * DT * acc, ed + DT * acc
    return es, ss


@pytest.mark.parametrize(("name", "hold"), [("smc", "sample"), ("smc", "midpoint"),
                                            ("stsmc", "sample"), ("stsmc", "midpoint"),
                                            ("asmc-gain", "sample"),
                                            ("asmc-gain", "midpoint")])
def test_implicit_law_follows_the_deadbeat_closed_form(name: str, hold: str) -> None:
    """Joint 2 started inside its band: the simulated e2, s2 equal the hand recursion to
    round-off, and e2 decays without overshoot. Under the sample hold the decay is the
    closed-form dominant root of z² − (1 − 3λh/2) z − λh/2 = 0 (the recursion's characteristic
    polynomial), z ≈ 1 − λh: the sliding mode e ∝ e^{−λt}, reached without a limit cycle."""
    e0 = 1e-5  # s0 = 1e-4: inside the bands dt K/m_z = 1.4e-3 and μ dt k2 = 3.4e-4
    ref = Constant((0.0, 0.4, 0.6))
    res = ct.simulate(ARM, make(name, hold=hold), ref, 0.3, q0=(0.0, 0.4 - e0, 0.6))
    n = res.t.size - 1
    es, ss = _deadbeat_recursion(e0, n, hold)
    np.testing.assert_allclose(res.e[:n, 1], es, rtol=1e-9, atol=1e-20)
    # e = q_d − q of q ≈ 0.4 m carries ~4e-17 m of rounding, λ times that in s: the floor
    np.testing.assert_allclose(res.diag["s2"][:n], ss, rtol=1e-9, atol=1e-14)
    if hold != "midpoint":
        lh = LAM * DT
        z = 0.5 * ((1 - 1.5 * lh) + math.sqrt((1 - 1.5 * lh) ** 2 + 2 * lh))
        ratio = res.e[n - 1, 1] / res.e[n - 2, 1]
        assert ratio == pytest.approx(z, rel=1e-9)
    assert np.all(np.diff(res.e[:n, 1]) < 0) and res.e[n - 1, 1] > 0  # no overshoot
    assert res.e[n - 1, 1] < 0.06 * e0


def test_the_branch_free_sign_step_gives_the_bits_of_the_general_one() -> None:
    # the default SMC loop uses implicit_sign_feedback (selects, so it vectorises); it must be
    # implicit_feedback with the sign switch bit for bit: inside and outside the band, on its
    # edge, at 0 and -0, without switching gain (k = 0), and NaN stays NaN
    rng = np.random.default_rng(7)
    hm = 1e-3 / 0.4
    cases = [(s, k, kd) for s in (0.0, -0.0, 1e-9, -1e-9, 0.02, -0.02, 0.2, -3.0,
                                  50.0 * hm, -50.0 * hm, math.inf, -math.inf)
             for k, kd in ((50.0, 500.0), (0.0, 500.0), (50.0, 0.0))]
    cases += [(float(s), 50.0, 700.0) for s in rng.normal(0.0, 0.2, 200)]
    for s, k, kd in cases:
        got = implicit_sign_feedback(s, k, kd, hm)
        want = implicit_feedback(s, 0.0, 0.01, k, kd, hm)
        assert (math.isnan(got) and math.isnan(want)) or got == want, (s, k, kd, got, want)
    assert math.isnan(implicit_sign_feedback(math.nan, 50.0, 500.0, hm))


@pytest.mark.parametrize(("name", "sample_order"), [("smc", 2), ("asmc-gain", 2), ("stsmc", 2),
                                                    ("fsmc", 1)])
def test_the_midpoint_hold_takes_out_most_of_the_hold_error(
        name: str, sample_order: int, record_figure: Callable[[str, float], None]) -> None:
    """On the exact model, tracking the physical sinusoid from on it, scored over 3-5 s (the
    start's e^{−λt} tail gone). Under the sample hold the deadbeat laws leave s ≈ τ̇_m h²/(2M̂) a
    period (:mod:`cyltrack.control.sliding`), an error of second order in the period; the
    implicit fuzzy step is not deadbeat (it keeps 1 − 0.10 of s a period on θ1 at 1 ms, a
    fraction that grows as h falls), so there the drift accumulates, to first order. Under the
    midpoint hold every law's error is of second order, and at least 3× smaller than the
    sample hold's on every joint at both periods (measured, and printed by the suite: smc 4.9×
    on each joint at 1 ms, orders 2.00 and 2.02; fsmc 50-84×, orders 1.08-1.10 against
    2.02-2.03)."""
    ref = Sinusoid(amplitude=(math.pi / 6, 0.15, 0.15), frequency=1.0, offset=(0.0, 0.375, 0.6))
    rmse = {}
    for hold in ("sample", "midpoint"):
        for dt in (2e-3, 1e-3):
            res = ct.simulate(ARM, make(name, hold=hold), ref, 5.0, dt_control=dt)
            assert not res.diverged
            rmse[hold, dt] = ct.metrics.rmse(res.t, res.e, window=(3.0, 5.0))
    for hold, want in (("sample", sample_order), ("midpoint", 2)):
        order = np.log2(rmse[hold, 2e-3] / rmse[hold, 1e-3])
        for j in range(3):
            record_figure(f"{name}, {hold} hold: order from 2 to 1 ms, joint {j + 1}",
                          float(order[j]))
        assert np.all(np.abs(order - want) < 0.2), (hold, order)
    for dt in (2e-3, 1e-3):
        ratio = rmse["sample", dt] / rmse["midpoint", dt]
        for j in range(3):
            record_figure(f"{name}: RMSE sample / midpoint hold at dt={dt:g}, joint {j + 1}",
                          float(ratio[j]))
        assert np.all(ratio > 3.0), (dt, rmse)
