"""Each control law of :mod:`cyltrack.control`, single-stepped against its equation by hand.

Every expected torque is written out here term by term from the law's docstring, with the arm's
closed-form dynamics of the docs' *Corrections*, §1 (payload 0):

    M(q)     = diag( J0 + m3 (q3 − c3)²,  m2 + m3,  m3 ),   J0 = ½ m1 l1² + ½ m2 l1² + I3
    C(q, q̇)  = m3 (q3 − c3) · [[ q̇3, 0, θ̇1 ], [ 0, 0, 0 ], [ −θ̇1, 0, 0 ]]
    G        = [ 0, (m2 + m3) g, 0 ],        F(q̇) = b ⊙ q̇ + f_c ⊙ tanh(q̇ / v_c)

and never with the package's own dynamics kernels or the laws' helpers. The nominal model carries
friction so that the F̂ term of each law is exercised. A law is called through its ``.py_func``
(plain Python) with the ABI arguments of :mod:`cyltrack.control.abi`; the last tests check that
the compiled law gives the same numbers, that the gains are validated, and the registry.
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any

import numpy as np
import pytest

from cyltrack.control import REGISTRY, make, names
from cyltrack.control.base import Controller
from cyltrack.control.fuzzy import infer
from cyltrack.control.rbf import centres_view, weights_view
from cyltrack.model import CylindricalArm
from cyltrack.model.params import ArmParameters

# --------------------------------------------------------------------------------------------
# one generic state: no component zero, every joint moving, s of both signs

Q = np.array([0.4, 0.3, 0.7])
QD = np.array([0.5, -0.2, 0.3])
Q_D = np.array([0.6, 0.35, 0.65])
QD_D = np.array([0.1, 0.05, -0.2])
QDD_D = np.array([-0.3, 0.4, 0.2])
T0 = 0.25
DT = 1.0e-3

#: the controller's nominal arm, with friction (Table 1 masses)
NOMINAL = CylindricalArm(viscous=(1.5, 7.0, 4.0), coulomb=(0.8, 5.0, 3.0), v_coulomb=0.2)
FRICTIONLESS = CylindricalArm()

#: per-joint gains all different, so a swapped index shows; s = (0.4, 0.55, −0.9) with these λ
LAM = np.array([4.0, 6.0, 8.0])
K = np.array([30.0, 60.0, 45.0])
KD = np.array([200.0, 900.0, 650.0])
EPS = np.array([0.01, 2.0, 0.5])  # |s|/ε = 40, 0.275, 1.8: sat both saturated and linear


# --------------------------------------------------------------------------------------------
# closed forms (docs: *Corrections*, §1), written here from the parameters' fields


def mass(p: ArmParameters, q: np.ndarray) -> np.ndarray:
    j0 = 0.5 * p.m1 * p.l1**2 + 0.5 * p.m2 * p.l1**2 + p.I3
    return np.diag([j0 + p.m3 * (q[2] - p.c3) ** 2, p.m2 + p.m3, p.m3])


def coriolis(p: ArmParameters, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    h = p.m3 * (q[2] - p.c3)
    return h * np.array([[qd[2], 0.0, qd[0]], [0.0, 0.0, 0.0], [-qd[0], 0.0, 0.0]])


def gravity(p: ArmParameters) -> np.ndarray:
    return np.array([0.0, (p.m2 + p.m3) * p.g, 0.0])


def friction(p: ArmParameters, qd: np.ndarray) -> np.ndarray:
    return np.asarray(p.viscous) * qd + np.asarray(p.coulomb) * np.tanh(qd / p.v_coulomb)


def slotine_li_torque(p: ArmParameters, lam: np.ndarray, q: np.ndarray = Q,
                      qd: np.ndarray = QD) -> tuple[np.ndarray, np.ndarray]:
    """(τ_m, s): τ_m = M q̈_r + C(q, q̇) q̇_r + G + F(q̇), q̇_r = q̇_d + λe, q̈_r = q̈_d + λė."""
    e = Q_D - q
    ed = QD_D - qd
    s = ed + lam * e
    qr_d = QD_D + lam * e
    qr_dd = QDD_D + lam * ed
    tm = mass(p, q) @ qr_dd + coriolis(p, q, qd) @ qr_d + gravity(p) + friction(p, qd)
    return tm, s


def printed_equivalent(p: ArmParameters, q: np.ndarray = Q, qd: np.ndarray = QD) -> np.ndarray:
    """Eq. 5 as printed: M q̈_d + C(q, q̇) q̇_d + G (no friction, no λ terms)."""
    return mass(p, q) @ QDD_D + coriolis(p, q, qd) @ QD_D + gravity(p)


SWITCH_BY_HAND = {
    "sign": lambda s, eps: np.sign(s),
    "ratio": lambda s, eps: s / (eps + np.abs(s)),
    "sat": lambda s, eps: np.clip(s / eps, -1.0, 1.0),
    "tanh": lambda s, eps: np.tanh(s / eps),
}


# --------------------------------------------------------------------------------------------
# calling a law through the ABI


class Step:
    """A law and its memory, stepped by hand: ``step(q, qd)`` → (τ, diag); ``state`` persists."""

    def __init__(self, ctrl: Controller, arm: CylindricalArm = NOMINAL, dt: float = DT,
                 compiled: bool = False) -> None:
        self.ctrl = ctrl
        self.fn = ctrl.law if compiled else ctrl.law.py_func
        self.gains = ctrl.law_gains()
        self.model = arm.pack().copy()
        self.state = np.ascontiguousarray(ctrl.initial_state(arm.params, dt), dtype=np.float64)
        self.dt = dt

    def __call__(self, q: np.ndarray = Q, qd: np.ndarray = QD,
                 t: float = T0) -> tuple[np.ndarray, dict[str, float]]:
        # one lane: q, q̇, τ and diag are (·, 1), the state is its (1, n_s) view
        tau = np.zeros((3, 1))
        diag = np.zeros((len(self.ctrl.diag_names), 1))
        self.fn(t, self.dt, np.array(q, dtype=np.float64).reshape(3, 1),
                np.array(qd, dtype=np.float64).reshape(3, 1), Q_D.copy(), QD_D.copy(),
                QDD_D.copy(), self.gains, self.model, self.state.reshape(1, -1), tau, diag)
        return tau[:, 0], dict(zip(self.ctrl.diag_names, diag[:, 0].tolist(), strict=True))


def close(a: Any, b: Any, rtol: float = 1e-12, atol: float = 1e-9) -> None:
    np.testing.assert_allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float),
                               rtol=rtol, atol=atol)


# --------------------------------------------------------------------------------------------
# sliding-mode laws


def test_generic_state_exercises_the_switches() -> None:
    """The state above is what the switch tests claim: s = (0.4, 0.55, −0.9)."""
    _, s = slotine_li_torque(NOMINAL.params, LAM)
    close(s, [0.4, 0.55, -0.9], atol=1e-14)
    assert abs(s[0]) > EPS[0] and abs(s[1]) < EPS[1] and abs(s[2]) > EPS[2]


@pytest.mark.parametrize("switch", ["sign", "ratio", "sat", "tanh"])
def test_smc_torque_by_hand(switch: str) -> None:
    """τ = M̂ q̈_r + Ĉ q̇_r + Ĝ + F̂ + K_D s + K sw(s) for each switching function."""
    ctrl = make("smc", lam=LAM, k=K, kd=KD, eps=EPS, switch=switch, discretisation="explicit")
    tau, diag = Step(ctrl)()
    tm, s = slotine_li_torque(NOMINAL.params, LAM)
    close(tau, tm + KD * s + K * SWITCH_BY_HAND[switch](s, EPS))
    close([diag["s1"], diag["s2"], diag["s3"]], s, atol=1e-14)


def test_smc_on_the_surface_is_the_model_torque() -> None:
    """On s = 0 the feedback terms vanish (continuous switches are 0 at 0): τ = τ_m.

    ``sign`` is left out: here s is 0 only to round-off (~1e-16) and sign(±1e-16) = ±1.
    """
    qd_on = QD_D + LAM * (Q_D - Q)          # ė = −λe ⇒ s = 0
    for switch in ("ratio", "sat", "tanh"):
        ctrl = make("smc", lam=LAM, k=K, kd=KD, eps=EPS, switch=switch)
        tau, diag = Step(ctrl)(qd=qd_on)
        tm, s = slotine_li_torque(NOMINAL.params, LAM, qd=qd_on)
        assert np.max(np.abs(s)) < 1e-15
        close(tau, tm)


def test_smc_paper_torque_by_hand_frictionless() -> None:
    """Eq. 4-7 as printed: τ = M̂ q̈_d + Ĉ(q, q̇) q̇_d + Ĝ − k sw(s) (minus sign, no λ terms)."""
    ctrl = make("smc-paper", lam=LAM, k=K, eps=EPS, switch="ratio")
    tau, diag = Step(ctrl, FRICTIONLESS)()
    _, s = slotine_li_torque(FRICTIONLESS.params, LAM)
    close(tau, printed_equivalent(FRICTIONLESS.params) - K * s / (EPS + np.abs(s)))
    close([diag["s1"], diag["s2"], diag["s3"]], s, atol=1e-14)


def test_smc_paper_torque_by_hand_has_no_friction_term() -> None:
    ctrl = make("smc-paper", lam=LAM, k=K, eps=EPS, switch="ratio")
    tau, _ = Step(ctrl, NOMINAL)()
    _, s = slotine_li_torque(NOMINAL.params, LAM)
    close(tau, printed_equivalent(NOMINAL.params) - K * s / (EPS + np.abs(s)))


# --------------------------------------------------------------------------------------------
# the neural laws

NN_GAINS: dict[str, Any] = dict(lam=LAM, k=K, kd=KD, eps=EPS, gamma=(20.0, 50.0, 80.0),
                                kappa=0.3, sigma=0.7, width=2.5, n_centres=40, seed=3,
                                switch="ratio", discretisation="explicit")
NN_DT = 0.01  # a long period, so the update is far above round-off


def has_bias(ctrl: Controller) -> bool:
    return getattr(ctrl.gains, "bias", "none") != "none"


def nn_weights(step: Step) -> np.ndarray:
    """W ((n + bias) × 3), read from the state (output-major there, W.T; the bias row last)."""
    n = int(step.ctrl.gains.n_centres)  # type: ignore[attr-defined]
    return weights_view(step.state, n, has_bias(step.ctrl)).T


def nn_setup(name: str, rng: np.random.Generator, **gains: Any) -> tuple[Step, np.ndarray]:
    """A neural law with a nonzero W ((n + bias) × 3) set in its state."""
    ctrl = make(name, **gains)
    step = Step(ctrl, FRICTIONLESS if name.endswith("paper") else NOMINAL, dt=NN_DT)
    n = int(ctrl.gains.n_centres)  # type: ignore[attr-defined]
    W = 5.0 * rng.standard_normal((n + has_bias(ctrl), 3))
    weights_view(step.state, n, has_bias(ctrl))[...] = W.T
    return step, W


def features_by_hand(step: Step, s: np.ndarray) -> np.ndarray:
    """φ_j = exp(−‖x − c_j‖² / (2 b²)), x = ((q − q_c)/q_s, q̇/q̇_s, s/s_s), then the bias unit's
    φ_0 if there is one: 1 ("constant") or exp(−‖s/s_s‖² / (2 b²)) ("surface")."""
    g = step.ctrl.gains
    n = int(g.n_centres)  # type: ignore[attr-defined]
    c = centres_view(step.ctrl.constants(), n, has_bias(step.ctrl)).T  # coordinate-major
    x = np.concatenate([(Q - np.asarray(g.q_c)) / np.asarray(g.q_s),  # type: ignore[attr-defined]
                        QD / np.asarray(g.qd_s), s / np.asarray(g.s_s)])  # type: ignore
    phi = np.exp(-np.sum((x - c) ** 2, axis=1) / (2.0 * g.width**2))  # type: ignore
    kind = getattr(g, "bias", "none")
    if kind == "none":
        return phi
    phi0 = 1.0 if kind == "constant" else math.exp(-float(np.sum(x[6:] ** 2))
                                                   / (2.0 * g.width**2))  # type: ignore
    return np.append(phi, phi0)


def test_rbf_centres_are_a_latin_hypercube_on_the_box(rng: np.random.Generator) -> None:
    """Each of the 9 coordinates puts exactly one centre in each of n equal strata of [−1.5, 1.5]
    (the Latin-hypercube property the docstring states)."""
    step, _ = nn_setup("asmc-nn", rng, **NN_GAINS)
    n = 40
    c = centres_view(step.ctrl.constants(), n, bias=True).T  # coordinate-major
    assert np.all(c >= -1.5) and np.all(c <= 1.5)
    strata = np.floor((c + 1.5) / 3.0 * n).astype(int)
    for k in range(9):
        assert sorted(strata[:, k].tolist()) == list(range(n))


#: per-joint s scales all different, so the e-modification's per-joint normalisation shows
NN_S_S = np.array([0.8, 1.5, 1.2])


@pytest.mark.parametrize(("robust", "bias"), [("e-mod", "surface"), ("e-mod", "constant"),
                                              ("e-mod", "none"), ("sigma", "surface"),
                                              ("projection", "surface"), ("none", "surface")])
def test_asmc_nn_torque_and_weight_update_by_hand(robust: str, bias: str,
                                                  rng: np.random.Generator) -> None:
    """τ = τ_m + K_D s + K sw(s) + Wᵀφ with the W *before* the update (φ with the bias unit's
    φ_0 last, if any), then per output j

    e-mod:       W⁺_j = (W_j + dt Γ_j φ s_j) / (1 + dt Γ_j κ |s_j| / s_s,j)
    sigma:       W⁺_j = (W_j + dt Γ_j φ s_j) / (1 + dt Γ_j σ)
    projection:  W⁺ = W + dt φ (Γ s)ᵀ, scaled back onto ‖W⁺‖_F ≤ w_max
    none:        W⁺ = W + dt φ (Γ s)ᵀ
    """
    w_max = 30.0
    step, W = nn_setup("asmc-nn", rng, **NN_GAINS, robust=robust, w_max=w_max, bias=bias,
                       s_s=NN_S_S)
    tau, diag = step()
    tm, s = slotine_li_torque(NOMINAL.params, LAM)
    phi = features_by_hand(step, s)
    assert 0.05 < phi[:40].max() < 1.0     # the features are neither saturated nor vanishing
    tau_nn = W.T @ phi
    close(tau, tm + KD * s + K * s / (EPS + np.abs(s)) + tau_nn)
    close([diag["tau_nn1"], diag["tau_nn2"], diag["tau_nn3"]], tau_nn)
    close([diag["s1"], diag["s2"], diag["s3"]], s, atol=1e-14)

    gamma = np.array(NN_GAINS["gamma"])
    grad = W + NN_DT * np.outer(phi, gamma * s)
    if robust == "e-mod":
        expected = grad / (1.0 + NN_DT * gamma * NN_GAINS["kappa"] * np.abs(s) / NN_S_S)
    elif robust == "sigma":
        expected = grad / (1.0 + NN_DT * gamma * NN_GAINS["sigma"])
    elif robust == "projection":
        assert np.linalg.norm(grad) > w_max  # the projection is active in this case
        expected = grad * (w_max / np.linalg.norm(grad))
    else:
        expected = grad
    close(nn_weights(step), expected)
    close(diag["W_norm"], np.linalg.norm(expected))
    if robust == "projection":
        close(diag["W_norm"], w_max)


def test_asmc_nn_projection_inactive_inside_the_ball(rng: np.random.Generator) -> None:
    """Inside ‖W‖_F ≤ w_max the projection law is the bare gradient law."""
    step, W = nn_setup("asmc-nn", rng, **NN_GAINS, robust="projection", w_max=1.0e4)
    step()
    _, s = slotine_li_torque(NOMINAL.params, LAM)
    phi = features_by_hand(step, s)
    expected = W + NN_DT * np.outer(phi, np.array(NN_GAINS["gamma"]) * s)
    close(nn_weights(step), expected)


def test_asmc_nn_with_zero_weights_and_no_adaptation_is_smc() -> None:
    """W = 0 and Γ = 0: τ_NN = 0 and asmc-nn gives exactly the smc torque (same defaults)."""
    tau_nn, diag = Step(make("asmc-nn", gamma=(0.0, 0.0, 0.0)))()
    tau_smc, _ = Step(make("smc"))()
    close(tau_nn, tau_smc, rtol=0, atol=0)
    assert diag["W_norm"] == 0.0


def test_asmc_nn_paper_torque_and_update_by_hand(rng: np.random.Generator) -> None:
    """Eq. 14: τ = M̂ q̈_d + Ĉ q̇_d + Ĝ − k s/(ε + |s|) + Wᵀφ;  eq. 11: W⁺ = W + dt γ φ sᵀ."""
    gains = {k: v for k, v in NN_GAINS.items()
             if k not in ("kd", "kappa", "sigma", "discretisation")}
    step, W = nn_setup("asmc-nn-paper", rng, **gains)
    tau, diag = step()
    _, s = slotine_li_torque(FRICTIONLESS.params, LAM)
    phi = features_by_hand(step, s)
    close(tau, printed_equivalent(FRICTIONLESS.params) - K * s / (EPS + np.abs(s)) + W.T @ phi)
    expected = W + NN_DT * np.outer(phi, np.array(gains["gamma"]) * s)
    close(nn_weights(step), expected)
    close(diag["W_norm"], np.linalg.norm(expected))


# --------------------------------------------------------------------------------------------
# computed torque, PD + gravity


def test_ctc_torque_by_hand() -> None:
    """τ = M̂ (q̈_d + K_v ė + K_p e) + Ĉ(q, q̇) q̇ + Ĝ + F̂(q̇)."""
    kp, kv = np.array([225.0, 100.0, 400.0]), np.array([30.0, 20.0, 40.0])
    tau, _ = Step(make("ctc", kp=kp, kv=kv))()
    p = NOMINAL.params
    a = QDD_D + kv * (QD_D - QD) + kp * (Q_D - Q)
    close(tau, mass(p, Q) @ a + coriolis(p, Q, QD) @ QD + gravity(p) + friction(p, QD))


def test_pd_gravity_torque_by_hand() -> None:
    """τ = K_p e + K_d ė + Ĝ (gravity only on the vertical joint, no friction term)."""
    kp, kd = np.array([100.0, 2500.0, 1600.0]), np.array([20.0, 600.0, 400.0])
    tau, _ = Step(make("pd-gravity", kp=kp, kd=kd))()
    close(tau, kp * (Q_D - Q) + kd * (QD_D - QD) + gravity(NOMINAL.params))


# --------------------------------------------------------------------------------------------
# PID: integral, filtered derivative, anti-windup

PID_KP = np.array([40.0, 800.0, 500.0])
PID_KI = np.array([30.0, 700.0, 400.0])
PID_KD = np.array([8.0, 110.0, 70.0])


def test_pid_integral_and_filtered_derivative_by_hand() -> None:
    """τ_k = K_p e_k + K_i I_k + K_d y_k + Ĝ₂, with I_k = Σ_{i<k} e_i dt (the integral of the
    samples before this one) and y the backward-Euler low-pass T_f ẏ + y = ė:
    T_f (y_k − y_{k−1})/dt + y_k = ė_k, started at y_0 = ė_0."""
    tf, dt = 0.02, 0.005
    step = Step(make("pid", kp=PID_KP, ki=PID_KI, kd=PID_KD, tf=tf), dt=dt)
    g2 = gravity(NOMINAL.params)
    qs = [Q, Q + np.array([0.01, -0.02, 0.03]), Q + np.array([-0.02, 0.01, 0.05])]
    qds = [QD, QD + np.array([0.3, -0.1, 0.2]), QD - np.array([0.2, 0.4, -0.1])]
    integral = np.zeros(3)
    y = None
    for q, qd in zip(qs, qds, strict=True):
        e, ed = Q_D - q, QD_D - qd
        y = ed.copy() if y is None else (tf * y / dt + ed) / (tf / dt + 1.0)
        tau, _ = step(q, qd)
        close(tau, PID_KP * e + PID_KI * integral + PID_KD * y + g2)
        integral = integral + e * dt
        close(step.state[0:3], integral, atol=1e-15)
        close(step.state[3:6], y)


def test_pid_without_gravity() -> None:
    step = Step(make("pid", kp=PID_KP, ki=PID_KI, kd=PID_KD, gravity=0))
    tau, _ = step()
    close(tau, PID_KP * (Q_D - Q) + PID_KD * (QD_D - QD))


@pytest.mark.parametrize("ed3", [2.0, -2.0])
def test_pid_anti_windup_freezes_only_when_saturated_and_winding(ed3: float) -> None:
    """Conditional integration: joint j freezes iff (u_j > τ_max,j and e_j > 0) or
    (u_j < −τ_max,j and e_j < 0). Cases set up explicitly (first call: y = ė, I = 0):
    joint 1 saturated high with e > 0 → frozen; joint 2 below its limit → integrates;
    joint 3 saturated with e < 0: high (ė3 = +2, the integral unwinds) → integrates,
    low (ė3 = −2) → frozen."""
    lim = np.array([4.0, 1000.0, 5.0])
    dt = 1e-3
    step = Step(make("pid", kp=PID_KP, ki=PID_KI, kd=PID_KD, tau_max=lim), dt=dt)
    qd = QD_D - np.array([-0.4, 0.25, ed3])          # ė = (−0.4, 0.25, ed3)
    e = Q_D - Q                                      # (0.2, 0.05, −0.05)
    tau, _ = step(Q, qd)
    u = PID_KP * e + PID_KD * (QD_D - qd) + gravity(NOMINAL.params)
    close(tau, u)                       # the law commands u itself; the actuator saturates
    assert u[0] > lim[0] and e[0] > 0 and abs(u[1]) < lim[1] and e[2] < 0
    if ed3 > 0:
        assert u[2] > lim[2]
        expected = np.array([0.0, e[1] * dt, e[2] * dt])
    else:
        assert u[2] < -lim[2]
        expected = np.array([0.0, e[1] * dt, 0.0])
    close(step.state[0:3], expected, rtol=0, atol=1e-18)


# --------------------------------------------------------------------------------------------
# super-twisting, adaptive gain, fuzzy


def test_stsmc_torque_and_v_update_by_hand() -> None:
    """τ = τ_m + K_D s + k1 |s|^½ sgn(s) + v;  v⁺ = v + dt k2 sgn(s) (explicit Euler)."""
    k1, k2 = np.array([5.0, 7.0, 9.0]), np.array([100.0, 200.0, 300.0])
    step = Step(make("stsmc", lam=LAM, kd=KD, k1=k1, k2=k2, discretisation="explicit"), dt=0.01)
    v0 = np.array([3.0, -2.0, 1.0])
    step.state[0:3] = v0
    tau, diag = step()
    tm, s = slotine_li_torque(NOMINAL.params, LAM)
    close(tau, tm + KD * s + k1 * np.sqrt(np.abs(s)) * np.sign(s) + v0)
    close([diag["v1"], diag["v2"], diag["v3"]], v0)
    close(step.state[0:3], v0 + 0.01 * k2 * np.sign(s))


def test_asmc_gain_torque_and_k_update_by_hand() -> None:
    """τ = τ_m + K_D s + K̂ sw(s);  K̂⁺ = clip(K̂ + dt (γ|s| − σ K̂), K_min, K_max)."""
    gamma, sigma, dt = np.array([100.0, 300.0, 50.0]), 0.5, 0.01
    k0 = np.array([40.0, 70.0, 20.0])
    ctrl = make("asmc-gain", lam=LAM, kd=KD, eps=EPS, gamma=gamma, sigma=sigma, k0=k0,
                switch="ratio", discretisation="explicit")
    step = Step(ctrl, dt=dt)
    close(step.state[0:3], k0, rtol=0, atol=0)      # initial_state starts at k0
    tau, diag = step()
    tm, s = slotine_li_torque(NOMINAL.params, LAM)
    close(tau, tm + KD * s + k0 * s / (EPS + np.abs(s)))
    close([diag["K1"], diag["K2"], diag["K3"]], k0)
    close(step.state[0:3], k0 + dt * (gamma * np.abs(s) - sigma * k0))


def test_asmc_gain_clips_to_its_bounds() -> None:
    """Upper clip: a huge γ on joint 2; lower clip: σ dt > 1 drives K̂ + dt(γ|s| − σK̂) < K_min."""
    dt = 0.01
    hi = Step(make("asmc-gain", lam=LAM, gamma=(0.0, 1.0e6, 0.0), k_max=(500.0, 800.0, 500.0)),
              dt=dt)
    hi()
    close(hi.state[0:3], [50.0 * (1 - dt * 0.5), 800.0, 50.0 * (1 - dt * 0.5)])
    lo = Step(make("asmc-gain", lam=LAM, gamma=(0.0, 0.0, 0.0), sigma=200.0, k0=(50, 50, 50),
                   k_min=(5.0, 6.0, 7.0)), dt=dt)
    lo()
    assert np.all(50.0 + dt * (0.0 - 200.0 * 50.0) < np.array([5.0, 6.0, 7.0]))
    close(lo.state[0:3], [5.0, 6.0, 7.0], rtol=0, atol=0)


@pytest.mark.parametrize("hold", ["sample", "midpoint"])
def test_fsmc_torque_by_hand(hold: str) -> None:
    """τ = τ_m + K_D s + K u(s/φ_s, ṡ_f/φ_ṡ), u from :func:`cyltrack.control.fuzzy.infer`;
    ṡ_f starts at 0 and then follows ṡ_f⁺ = ṡ_f + dt/(T_f + dt) · ((s − s_prev)/dt − ṡ_f).
    With the midpoint hold the second period's τ_m is τ_m,2 + ½(τ_m,2 − τ_m,1)."""
    k, phi_s, phi_sd, tf, dt = (np.array([100.0, 80.0, 60.0]), np.array([0.5, 1.0, 2.0]),
                                np.array([5.0, 20.0, 50.0]), 0.002, 1e-3)
    step = Step(make("fsmc", lam=LAM, kd=KD, k=k, phi_s=phi_s, phi_sd=phi_sd, tf=tf,
                     discretisation="explicit", hold=hold), dt=dt)
    tau, diag = step()
    tm, s = slotine_li_torque(NOMINAL.params, LAM)
    u = np.array([infer(s[j] / phi_s[j], 0.0) for j in range(3)])
    close(tau, tm + KD * s + k * u)
    close([diag["u1"], diag["u2"], diag["u3"]], u)
    # second period, a new state: ṡ is the filtered backward difference
    q2, qd2 = Q + np.array([0.001, -0.002, 0.003]), QD + np.array([0.05, 0.1, -0.08])
    tau2, diag2 = step(q2, qd2)
    tm2, s2 = slotine_li_torque(NOMINAL.params, LAM, q2, qd2)
    sdf = dt / (tf + dt) * ((s2 - s) / dt)
    u2 = np.array([infer(s2[j] / phi_s[j], sdf[j] / phi_sd[j]) for j in range(3)])
    assert np.all(np.abs(sdf / phi_sd) > 0.05)  # the ṡ input matters in this case
    held = tm2 + 0.5 * (tm2 - tm) if hold == "midpoint" else tm2
    close(tau2, held + KD * s2 + k * u2)
    close([diag2["u1"], diag2["u2"], diag2["u3"]], u2)


# --------------------------------------------------------------------------------------------
# compiled == plain Python


DISCRETISED = [n for n in sorted(REGISTRY) if "discretisation" in REGISTRY[n].gains_type._choices]


@pytest.mark.parametrize(("name", "extra"), [(n, {}) for n in sorted(REGISTRY)]
                         + [(n, {"discretisation": "explicit"}) for n in DISCRETISED]
                         + [(n, {"switch": s}) for n in ("smc", "asmc-gain")
                            for s in ("ratio", "sat", "tanh")])
def test_compiled_law_equals_py_func(name: str, extra: dict[str, str],
                                     rng: np.random.Generator) -> None:
    """Three consecutive periods (so the laws' memory is exercised) give the same torque,
    diagnostics and state compiled and in plain Python, to 1e-12 relative: the default
    (implicit) step, the explicit one, and the implicit step of each continuous switch."""
    ctrl = make(name, **extra)
    steps = [Step(ctrl, compiled=c) for c in (False, True)]
    if name.startswith("asmc-nn"):
        n = int(ctrl.gains.n_centres)  # type: ignore[attr-defined]
        W = rng.standard_normal((3, n + has_bias(ctrl)))
        for st in steps:
            weights_view(st.state, n, has_bias(ctrl))[...] = W
    deltas = [np.zeros(3), np.array([0.01, -0.02, 0.03]), np.array([-0.02, 0.01, 0.05])]
    for k, d in enumerate(deltas):
        (tau_p, diag_p), (tau_c, diag_c) = (st(Q + d, QD - 3 * d, T0 + k * DT) for st in steps)
        close(tau_c, tau_p, rtol=1e-12, atol=1e-12)
        close(list(diag_c.values()), list(diag_p.values()), rtol=1e-12, atol=1e-12)
        close(steps[1].state, steps[0].state, rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------------------------
# gain validation and the registry


def _numeric_fields(ctrl_name: str) -> list[str]:
    g = REGISTRY[ctrl_name].gains_type
    return [f.name for f in fields(g) if f.name not in g._choices]


CASES = [(n, f) for n in sorted(REGISTRY) for f in _numeric_fields(n)]


@pytest.mark.parametrize(("ctrl_name", "gain"), CASES)
def test_nan_gain_is_rejected_by_name(ctrl_name: str, gain: str) -> None:
    default = getattr(REGISTRY[ctrl_name].gains_type(), gain)
    bad = (math.nan, 1.0, 1.0) if isinstance(default, tuple) else math.nan
    with pytest.raises(ValueError, match=rf"\.{gain}: "):
        make(ctrl_name, **{gain: bad})


SIGNED = [(n, f) for n, f in CASES
          if f in REGISTRY[n].gains_type._positive + REGISTRY[n].gains_type._nonnegative]


@pytest.mark.parametrize(("ctrl_name", "gain"), SIGNED)
def test_negative_gain_is_rejected_by_name(ctrl_name: str, gain: str) -> None:
    default = getattr(REGISTRY[ctrl_name].gains_type(), gain)
    bad = (1.0, -1.0, 1.0) if isinstance(default, tuple) else -1.0
    with pytest.raises(ValueError, match=rf"\.{gain}: "):
        make(ctrl_name, **{gain: bad})


@pytest.mark.parametrize(("ctrl_name", "gain"),
                         [(n, f) for n, f in SIGNED if f in REGISTRY[n].gains_type._positive])
def test_zero_positive_gain_is_rejected_by_name(ctrl_name: str, gain: str) -> None:
    default = getattr(REGISTRY[ctrl_name].gains_type(), gain)
    bad = (1.0, 1.0, 0.0) if isinstance(default, tuple) else 0.0
    with pytest.raises(ValueError, match=rf"\.{gain}: "):
        make(ctrl_name, **{gain: bad})


@pytest.mark.parametrize("bad", [(1.0, 2.0), (1.0, 2.0, 3.0, 4.0), [[1.0, 2.0, 3.0]], "x"])
def test_wrong_length_per_joint_gain_is_rejected_by_name(bad: Any) -> None:
    with pytest.raises(ValueError, match=r"SMCGains\.k: "):
        make("smc", k=bad)


@pytest.mark.parametrize("ctrl_name", sorted(REGISTRY))
def test_scalar_for_per_joint_gain_keeps_the_packed_layout(ctrl_name: str) -> None:
    """One number for a per-joint field is broadcast to the three joints (or rejected by name):
    it never changes the packed layout the compiled law reads, and equals the explicit triple."""
    g = REGISTRY[ctrl_name].gains_type()
    per_joint = [f.name for f in fields(g) if isinstance(getattr(g, f.name), tuple)]
    n = g.pack().shape[0]
    for name in per_joint:
        value = getattr(g, name)[0]
        try:
            c = make(ctrl_name, **{name: value})
        except ValueError as exc:
            assert f".{name}: " in str(exc)
            continue
        assert c.gains.pack().shape[0] == n, name
        np.testing.assert_array_equal(c.gains.pack(),
                                      make(ctrl_name, **{name: (value,) * 3}).gains.pack())


def test_per_joint_value_for_scalar_gain_is_rejected_by_name() -> None:
    wrong = []
    for ctrl_name in sorted(REGISTRY):
        g = REGISTRY[ctrl_name].gains_type()
        for name in _numeric_fields(ctrl_name):
            if isinstance(getattr(g, name), tuple):
                continue
            try:
                c = make(ctrl_name, **{name: (1.0, 1.0, 1.0)})
            except ValueError as exc:
                if name not in str(exc):
                    wrong.append(f"{ctrl_name}.{name}: message {exc}")
                continue
            except Exception as exc:  # any other exception type is the bug
                wrong.append(f"{ctrl_name}.{name}: {type(exc).__name__}")
                continue
            if c.gains.pack().shape != g.pack().shape:
                wrong.append(f"{ctrl_name}.{name}: accepted, packed layout changed")
    assert not wrong, wrong


@pytest.mark.parametrize("bad", [("a", 1.0, 2.0), {"a": 1}, object()])
def test_non_numeric_gain_is_rejected_by_name(bad: Any) -> None:
    with pytest.raises(ValueError, match=r"SMCGains\.k"):
        make("smc", k=bad)


def test_unknown_gain_unknown_controller_bad_choices() -> None:
    with pytest.raises(ValueError, match="foo"):
        make("smc", foo=1)
    with pytest.raises(ValueError, match="no-such-law"):
        make("no-such-law")
    with pytest.raises(ValueError, match=r"\.switch: .*signum"):
        make("smc", switch="signum")
    with pytest.raises(ValueError, match=r"\.robust: .*leaky"):
        make("asmc-nn", robust="leaky")
    with pytest.raises(ValueError, match=r"n_centres"):
        make("asmc-nn", n_centres=2.5)
    with pytest.raises(ValueError, match=r"k0"):
        make("asmc-gain", k0=(600.0, 50.0, 50.0))         # above k_max = 100
    with pytest.raises(ValueError, match=r"\.discretisation: .*backward"):
        make("stsmc", discretisation="backward")
    with pytest.raises(ValueError, match=r"tau_max"):
        make("pid", tau_max=(1.0, math.nan, 1.0))
    with pytest.raises(ValueError, match=r"gravity"):
        make("pid", gravity=0.5)


def test_registry_names() -> None:
    expected = {"asmc-nn", "asmc-nn-paper", "smc", "smc-paper", "fsmc", "pid", "ctc", "stsmc",
                "asmc-gain"}
    assert expected <= set(names())
    for name in names():
        ctrl = make(name)
        assert ctrl.name == name
        assert isinstance(ctrl, REGISTRY[name])


def test_controllers_are_immutable() -> None:
    ctrl = make("smc")
    with pytest.raises(AttributeError):
        ctrl.gains = make("smc", k=(1.0, 1.0, 1.0)).gains  # type: ignore[misc]
