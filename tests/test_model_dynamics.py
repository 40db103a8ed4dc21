"""Structural properties of CylindricalArm's dynamics, checked with hypothesis.

For random parameters (masses, payload, inertia, friction) and states:

- M(q) is symmetric positive definite, with eigenvalues ≥ min(J0, m3 + m_p) (M11 ≥ J0);
- Ṁ − 2C is skew-symmetric, Ṁ = Σ_k ∂M/∂q_k q̇_k by central differences (exact for M quadratic
  in q, up to rounding);
- C q̇ + G + F is the bias, and nothing depends on θ1 or q2 (θ1 is cyclic, gravity is uniform);
- inverse_dynamics ∘ forward_dynamics is the identity on τ, and the converse on q̈;
- with τ = 0 and no friction the energy E = ½ q̇ᵀMq̇ + m_z g q2 is conserved along a DOP853
  solution (rtol = atol = 1e-12): relative drift |E(t) − E(0)| / |E(0)| ≤ 1e-9 over 5 s;
- with friction, dE/dt = q̇ᵀτ − q̇ᵀF(q̇) (power balance), dE/dt from a five-point difference of E
  along the state derivative, exact for E quartic in the state.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from cyltrack.model import ArmParameters, CylindricalArm

SETTINGS = settings(max_examples=40, deadline=None)


def real(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


vec3 = st.tuples(real(-3.0, 3.0), real(-3.0, 3.0), real(-3.0, 3.0)).map(np.array)


@st.composite
def arms(draw: st.DrawFn, friction: bool = True) -> CylindricalArm:
    fric = st.tuples(real(0.0, 5.0), real(0.0, 5.0), real(0.0, 5.0))
    return CylindricalArm(ArmParameters(
        m1=draw(real(1.0, 60.0)), m2=draw(real(1.0, 60.0)), m3=draw(real(1.0, 60.0)),
        payload=draw(real(0.0, 5.0)), I3=draw(real(0.05, 3.0)), l1=draw(real(0.01, 0.2)),
        c3=draw(real(0.0, 0.9)),
        viscous=draw(fric) if friction else (0.0, 0.0, 0.0),
        coulomb=draw(fric) if friction else (0.0, 0.0, 0.0),
        v_coulomb=draw(real(0.005, 1.0))))


@SETTINGS
@given(arm=arms(), q=vec3)
def test_mass_matrix_symmetric_positive_definite(arm: CylindricalArm, q: np.ndarray) -> None:
    M = arm.mass_matrix(q)
    assert np.array_equal(M, M.T)
    np.linalg.cholesky(M)  # raises LinAlgError unless positive definite
    p = arm.params
    bound = min(p.J0, p.m3 + p.payload)
    assert np.linalg.eigvalsh(M)[0] >= bound * (1.0 - 1e-14)


def mass_matrix_rate(arm: CylindricalArm, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Ṁ = Σ_k ∂M/∂q_k q̇_k = d/ds M(q + s q̇) at s = 0, by a central difference."""
    s = 1e-3
    return (arm.mass_matrix(q + s * qd) - arm.mass_matrix(q - s * qd)) / (2.0 * s)


@SETTINGS
@given(arm=arms(), q=vec3, qd=vec3)
def test_mdot_minus_two_c_is_skew(arm: CylindricalArm, q: np.ndarray, qd: np.ndarray) -> None:
    Md = mass_matrix_rate(arm, q, qd)
    C = arm.coriolis(q, qd)
    N = Md - 2.0 * C
    scale = max(np.linalg.norm(Md), np.linalg.norm(C), 1.0)
    assert np.linalg.norm(N + N.T) <= 1e-9 * scale
    # and C q̇ is the Coriolis/centripetal part of the bias
    np.testing.assert_allclose(C @ qd + arm.gravity(q) + arm.friction(qd), arm.bias(q, qd),
                               rtol=1e-13, atol=1e-12)


@SETTINGS
@given(arm=arms(), q=vec3, qd=vec3, theta=real(-10.0, 10.0), z=real(-5.0, 5.0))
def test_dynamics_do_not_depend_on_theta1_or_q2(arm: CylindricalArm, q: np.ndarray,
                                                qd: np.ndarray, theta: float, z: float) -> None:
    q2 = np.array([theta, z, q[2]])
    np.testing.assert_array_equal(arm.mass_matrix(q), arm.mass_matrix(q2))
    np.testing.assert_array_equal(arm.coriolis(q, qd), arm.coriolis(q2, qd))
    np.testing.assert_array_equal(arm.bias(q, qd), arm.bias(q2, qd))


@SETTINGS
@given(arm=arms(), q=vec3, qd=vec3, tau=vec3.map(lambda x: 100.0 * x), qdd=vec3)
def test_inverse_and_forward_dynamics_are_inverses(arm: CylindricalArm, q: np.ndarray,
                                                   qd: np.ndarray, tau: np.ndarray,
                                                   qdd: np.ndarray) -> None:
    scale = max(np.linalg.norm(tau), np.linalg.norm(arm.bias(q, qd)), 1.0)
    back = arm.inverse_dynamics(q, qd, arm.forward_dynamics(q, qd, tau))
    assert np.linalg.norm(back - tau) <= 1e-12 * scale
    tau_id = arm.inverse_dynamics(q, qd, qdd)
    acc = arm.forward_dynamics(q, qd, tau_id)
    m_min = np.linalg.eigvalsh(arm.mass_matrix(q))[0]   # q̈ error ≤ τ error / λ_min(M)
    scale = max(np.linalg.norm(tau_id), np.linalg.norm(arm.bias(q, qd)), 1.0) / m_min
    assert np.linalg.norm(acc - qdd) <= 1e-12 * scale


@settings(max_examples=15, deadline=None)
@given(arm=arms(friction=False), theta=real(-np.pi, np.pi), z=real(0.05, 0.70),
       r=real(0.30, 0.90), qd=vec3)
def test_energy_is_conserved_without_torque_or_friction(arm: CylindricalArm, theta: float,
                                                        z: float, r: float,
                                                        qd: np.ndarray) -> None:
    """E(0) ≥ m_z g q2 ≥ m_z g·0.05 > 0 here (q2 within its limits), so |E(0)| is a fair scale."""
    assert free_motion_drift(arm, np.concatenate(([theta, z, r], qd))) <= 1e-9


def free_motion_drift(arm: CylindricalArm, x0: np.ndarray, duration: float = 5.0) -> float:
    """max_t |E(t) − E(0)| / |E(0)| along a DOP853 solution with τ = 0 (rtol = atol = 1e-12)."""
    zero = np.zeros(3)

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        return np.concatenate((x[3:], arm.forward_dynamics(x[:3], x[3:], zero)))

    sol = solve_ivp(rhs, (0.0, duration), x0, method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=np.linspace(0.0, duration, 51))
    assert sol.success
    E = np.array([arm.energy(x[:3], x[3:]) for x in sol.y.T])
    assert E[0] > 0.0
    return float(np.max(np.abs(E - E[0])) / abs(E[0]))


def test_energy_drift_of_the_default_arm(record_figure: Callable[[str, float], None]) -> None:
    """The figure quoted in the docs' *Corrections*, §1 (Table 1 arm, 5 s of free motion)."""
    x0 = np.array([0.0, 0.3, 0.6, 2.0, 0.5, 0.3])
    drift = free_motion_drift(CylindricalArm(), x0)
    record_figure("energy drift, free motion 5 s, DOP853 tol 1e-12", drift)
    assert drift <= 1e-9


@SETTINGS
@given(arm=arms(friction=True), q=vec3, qd=vec3, tau=vec3.map(lambda x: 100.0 * x))
def test_power_balance_with_friction(arm: CylindricalArm, q: np.ndarray, qd: np.ndarray,
                                     tau: np.ndarray) -> None:
    """dE/dt = q̇ᵀτ − q̇ᵀF(q̇). E(x + s ẋ) is a quartic in s, so the five-point derivative
    [8(E(s) − E(−s)) − (E(2s) − E(−2s))] / (12 s) is exact up to rounding."""
    qdd = arm.forward_dynamics(q, qd, tau)

    def E(s: float) -> float:
        return arm.energy(q + s * qd, qd + s * qdd)

    s = 1e-3
    dEdt = (8.0 * (E(s) - E(-s)) - (E(2 * s) - E(-2 * s))) / (12.0 * s)
    power = qd @ tau - qd @ arm.friction(qd)
    scale = np.abs(qd) @ (np.abs(tau) + np.abs(arm.friction(qd))) + abs(arm.energy(q, qd)) + 1.0
    assert abs(dEdt - power) <= 1e-9 * scale
    # negative control: dropping friction breaks the balance whenever friction does work
    if abs(qd @ arm.friction(qd)) > 1e-3 * scale:
        assert abs(dEdt - qd @ tau) > 1e-9 * scale
