"""Compiled dynamics of the consistent (Lagrangian) cylindrical arm (docs: *Corrections*, §1).

With h(q3) = m3 (q3 − c3) + m_p q3 (first moment of arm and tip payload about the vertical axis)
and m_z = m2 + m3 + m_p:

    M(q)     = diag( J0 + m3 (q3 − c3)² + m_p q3²,  m_z,  m3 + m_p )
    C(q, q̇)  = h · [[ q̇3, 0, θ̇1 ], [ 0, 0, 0 ], [ −θ̇1, 0, 0 ]]        (Christoffel form)
    G(q)     = [ 0, m_z g, 0 ]
    F(q̇)     = b ⊙ q̇ + f_c ⊙ tanh(q̇ / v_c)                             (viscous + smoothed Coulomb)
    M q̈ + C q̇ + G + F = τ

Every kernel reads the packed parameter vector ``p`` of :class:`ArmParameters` and writes into an
output array it is given: no allocation, no state. These are the functions the simulator loop and
the control laws call; the Python methods of :class:`CylindricalArm` call the same ones.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from cyltrack.model.params import P_C3, P_COUL, P_G, P_J0, P_M2, P_M3, P_MP, P_VC, P_VISC


@njit(cache=True, inline="always")
def _h(p: np.ndarray, q3: float) -> float:
    return p[P_M3] * (q3 - p[P_C3]) + p[P_MP] * q3


@njit(cache=True, inline="always")
def _friction1(p: np.ndarray, v: float, i: int, vc: float, coulomb: bool) -> float:
    # tanh dominates the cost of a dynamics call: skip it when the arm has no Coulomb friction
    f = p[P_VISC + i] * v
    if coulomb and p[P_COUL + i] != 0.0:
        f += p[P_COUL + i] * math.tanh(v / vc)
    return f


@njit(cache=True, inline="always")
def mass_diag_s(p: np.ndarray, q3: float) -> tuple[float, float, float]:
    """diag M(q) as scalars (M depends on q3 alone)."""
    r = q3 - p[P_C3]
    return (p[P_J0] + p[P_M3] * r * r + p[P_MP] * q3 * q3, p[P_M2] + p[P_M3] + p[P_MP],
            p[P_M3] + p[P_MP])


@njit(cache=True, inline="always")
def coriolis_times_s(p: np.ndarray, q3: float, qd1: float, qd3: float, v1: float,
                     v3: float) -> tuple[float, float]:
    """Rows 1 and 3 of C(q, q̇) v as scalars (row 2 is zero)."""
    h = _h(p, q3)
    return h * (qd3 * v1 + qd1 * v3), -h * qd1 * v1


@njit(cache=True, inline="always")
def gravity2_s(p: np.ndarray) -> float:
    """G_2, the only non-zero entry of G."""
    return (p[P_M2] + p[P_M3] + p[P_MP]) * p[P_G]


@njit(cache=True, inline="always")
def friction_s(p: np.ndarray, v1: float, v2: float, v3: float,
               coulomb: bool = True) -> tuple[float, float, float]:
    """F(q̇) as scalars.

    ``coulomb=False`` leaves the Coulomb terms out, exact when :func:`has_coulomb` is False: a
    caller that has checked that once keeps the ``tanh`` call (and its branch) out of a loop
    that should vectorise.
    """
    vc = p[P_VC]
    return (_friction1(p, v1, 0, vc, coulomb), _friction1(p, v2, 1, vc, coulomb),
            _friction1(p, v3, 2, vc, coulomb))


@njit(cache=True, inline="always")
def has_coulomb(p: np.ndarray) -> bool:
    """Whether the packed parameters ``p`` have a non-zero Coulomb friction level."""
    return p[P_COUL] != 0.0 or p[P_COUL + 1] != 0.0 or p[P_COUL + 2] != 0.0


@njit(cache=True)
def mass_matrix_k(p: np.ndarray, q: np.ndarray, out: np.ndarray) -> None:
    """out (3, 3) ← M(q)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = 0.0
    out[0, 0], out[1, 1], out[2, 2] = mass_diag_s(p, q[2])


@njit(cache=True)
def mass_diag_k(p: np.ndarray, q: np.ndarray, out: np.ndarray) -> None:
    """out (3,) ← diag M(q); M is diagonal for this arm."""
    out[0], out[1], out[2] = mass_diag_s(p, q[2])


@njit(cache=True)
def mass_diag_many(P: np.ndarray, q3: np.ndarray, out: np.ndarray) -> None:
    """out (N, 3) ← diag M of the packed plants P (N, P_SIZE), each at its own q3 (N,)."""
    for i in range(P.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = mass_diag_s(P[i], q3[i])


@njit(cache=True)
def gravity2_many(P: np.ndarray, out: np.ndarray) -> None:
    """out (N,) ← G_2 of the packed plants P (N, P_SIZE) (:func:`gravity2_s`)."""
    for i in range(P.shape[0]):
        out[i] = gravity2_s(P[i])


@njit(cache=True)
def coriolis_k(p: np.ndarray, q: np.ndarray, qd: np.ndarray, out: np.ndarray) -> None:
    """out (3, 3) ← C(q, q̇), the Christoffel-symbol matrix (Ṁ − 2C is skew)."""
    h = _h(p, q[2])
    for i in range(3):
        for j in range(3):
            out[i, j] = 0.0
    out[0, 0] = h * qd[2]
    out[0, 2] = h * qd[0]
    out[2, 0] = -h * qd[0]


@njit(cache=True)
def coriolis_times_k(p: np.ndarray, q: np.ndarray, qd: np.ndarray, v: np.ndarray,
                     out: np.ndarray) -> None:
    """out (3,) ← C(q, q̇) v."""
    out[0], out[2] = coriolis_times_s(p, q[2], qd[0], qd[2], v[0], v[2])
    out[1] = 0.0


@njit(cache=True)
def gravity_k(p: np.ndarray, q: np.ndarray, out: np.ndarray) -> None:
    """out (3,) ← G(q)."""
    out[0] = 0.0
    out[1] = gravity2_s(p)
    out[2] = 0.0


@njit(cache=True)
def friction_k(p: np.ndarray, qd: np.ndarray, out: np.ndarray) -> None:
    """out (3,) ← F(q̇) = b q̇ + f_c tanh(q̇ / v_c)."""
    out[0], out[1], out[2] = friction_s(p, qd[0], qd[1], qd[2])


@njit(cache=True)
def bias_k(p: np.ndarray, q: np.ndarray, qd: np.ndarray, out: np.ndarray) -> None:
    """out (3,) ← C(q, q̇) q̇ + G(q) + F(q̇): everything but M q̈."""
    c1, c3 = coriolis_times_s(p, q[2], qd[0], qd[2], qd[0], qd[2])
    f1, f2, f3 = friction_s(p, qd[0], qd[1], qd[2])
    out[0] = c1 + f1
    out[1] = gravity2_s(p) + f2
    out[2] = c3 + f3


@njit(cache=True, inline="always")
def accel_s(p: np.ndarray, q3: float, v1: float, v2: float, v3: float, u1: float, u2: float,
            u3: float, coulomb: bool = True) -> tuple[float, float, float]:
    """q̈ for joint velocities (v1, v2, v3) and torques (u1, u2, u3), as scalars.

    M and C depend on q3 alone, so that is the only position needed. This is the single
    implementation of the forward dynamics: the array kernel below and the simulation engine's
    RK4 (:func:`cyltrack.sim.engine.rk4_step`, and its stages over the lanes in
    :func:`cyltrack.sim.engine.rk4_lanes`) call it. ``p`` is the packed
    parameter array or a tuple of its values (what the engine reads from a lane);
    ``coulomb=False`` as in :func:`friction_s`.
    """
    m11, mz, m33 = mass_diag_s(p, q3)
    c1, c3 = coriolis_times_s(p, q3, v1, v3, v1, v3)
    f1, f2, f3 = friction_s(p, v1, v2, v3, coulomb)
    # m_z and m33 are constants of the plant: as reciprocals, the four stages of an RK4 step
    # (inlined into one function) share one division each instead of four (m11 varies with q3)
    a1 = (u1 - c1 - f1) / m11
    a2 = (u2 - gravity2_s(p) - f2) * (1.0 / mz)
    a3 = (u3 - c3 - f3) * (1.0 / m33)
    return a1, a2, a3


@njit(cache=True)
def forward_dynamics_k(p: np.ndarray, q: np.ndarray, qd: np.ndarray, tau: np.ndarray,
                       out: np.ndarray) -> None:
    """out (3,) ← q̈ = M(q)⁻¹ (τ − C q̇ − G − F)."""
    a1, a2, a3 = accel_s(p, q[2], qd[0], qd[1], qd[2], tau[0], tau[1], tau[2])
    out[0] = a1
    out[1] = a2
    out[2] = a3


@njit(cache=True)
def inverse_dynamics_k(p: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                       out: np.ndarray) -> None:
    """out (3,) ← τ = M(q) q̈ + C q̇ + G + F."""
    m1, m2, m3 = mass_diag_s(p, q[2])
    bias_k(p, q, qd, out)
    out[0] += m1 * qdd[0]
    out[1] += m2 * qdd[1]
    out[2] += m3 * qdd[2]


@njit(cache=True)
def energy_k(p: np.ndarray, q: np.ndarray, qd: np.ndarray) -> float:
    """Kinetic plus potential energy, ½ q̇ᵀ M q̇ + m_z g q2 (zero of potential at q2 = 0)."""
    m1, m2, m3 = mass_diag_s(p, q[2])
    return 0.5 * (m1 * qd[0] ** 2 + m2 * qd[1] ** 2 + m3 * qd[2] ** 2) + gravity2_s(p) * q[1]
