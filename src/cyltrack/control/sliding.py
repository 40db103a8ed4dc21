"""The pieces the sliding-mode laws share: the surface, the model-based torque, the switch.

With e = q_d − q (eq. 3's convention) and λ > 0 per joint:

    s     = ė + λ e                       sliding variable (eq. 3)
    q̇_r   = q̇_d + λ e                     reference velocity, s = q̇_r − q̇
    q̈_r   = q̈_d + λ ė
    τ_m   = M̂(q) q̈_r + Ĉ(q, q̇) q̇_r + Ĝ(q) + F̂(q̇)      (Slotine & Li, 1991, eq. 9.22)

with the nominal model's M̂, Ĉ, Ĝ, F̂. Then M ṡ + C s = −(τ − τ_m) + Δ, where Δ is the torque
the nominal model misses: every term the law adds with the sign of s (K_D s, K·sw(s), τ_NN)
drives s to zero. The printed law (eq. 5) uses q̈_d and q̇_d instead of q̈_r and q̇_r
(:func:`sliding_terms` with ``printed=True``).

Switching functions sw(s), selected by code: 0 sign(s); 1 s/(ε + |s|) (eq. 7);
2 sat(s/ε); 3 tanh(s/ε).

These are scalar, inlined functions: a control law runs every period inside the compiled loop,
and temporary arrays or array views there cost more than the arithmetic.
"""

from __future__ import annotations

import math

from numba import njit

from cyltrack.control.abi import fixed_tuple
from cyltrack.model.dynamics import coriolis_times_s, friction_s, gravity2_s, mass_diag_s
from cyltrack.model.params import P_SIZE

SWITCHES = ("sign", "ratio", "sat", "tanh")


@njit(cache=True, inline="always")
def switch(s: float, kind: float, eps: float) -> float:
    k = int(kind)
    if k == 1:  # the default first
        return s / (eps + abs(s))
    if k == 0:
        return 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    if k == 2:
        x = s / eps
        return 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)
    return math.tanh(s / eps)


@njit(cache=True, inline="always")
def shared_inputs(model, q_d, qd_d, qdd_d):
    """The nominal model and the reference sample as tuples: values, not memory.

    A law reads these before its loop over lanes and passes them in; read from their arrays
    inside the loop, each load would be repeated per lane (LLVM cannot prove that the law's
    stores to τ and diag leave them unchanged) and the loop would not vectorise.
    """
    return (fixed_tuple(model, P_SIZE), (q_d[0], q_d[1], q_d[2]),
            (qd_d[0], qd_d[1], qd_d[2]), (qdd_d[0], qdd_d[1], qdd_d[2]))


@njit(cache=True, inline="always")
def sliding_terms(model, gains, il, q, qd, lane, q_d, qd_d, qdd_d, printed, coulomb=True):
    """(s1, s2, s3, τ_m1, τ_m2, τ_m3) of lane ``lane`` (column of q, q̇) with λ = gains[il : il + 3].

    ``il`` is the caller's offset of λ in ``gains`` (a law's ``G_LAM``), or 0 when ``gains`` is
    λ itself as a 3-tuple. ``model``, ``gains`` and the reference may be arrays or tuples
    (:func:`shared_inputs`). ``coulomb=False`` leaves out the Coulomb terms of F̂ (exact when the
    nominal model has none, ``has_coulomb``; see :func:`~cyltrack.model.dynamics.friction_s`).

    ``printed=False``: τ_m = M̂ q̈_r + Ĉ q̇_r + Ĝ + F̂ (corrected); ``printed=True``: eq. 5 as
    printed, M̂ q̈_d + Ĉ q̇_d + Ĝ (no friction term).
    """
    x1, x2, x3 = q[0, lane], q[1, lane], q[2, lane]
    v1, v2, v3 = qd[0, lane], qd[1, lane], qd[2, lane]
    e1, e2, e3 = q_d[0] - x1, q_d[1] - x2, q_d[2] - x3
    d1, d2, d3 = qd_d[0] - v1, qd_d[1] - v2, qd_d[2] - v3
    l1, l2, l3 = gains[il], gains[il + 1], gains[il + 2]
    s1, s2, s3 = d1 + l1 * e1, d2 + l2 * e2, d3 + l3 * e3
    if printed:
        r1, r3 = qd_d[0], qd_d[2]
        a1, a2, a3 = qdd_d[0], qdd_d[1], qdd_d[2]
    else:
        r1, r3 = qd_d[0] + l1 * e1, qd_d[2] + l3 * e3
        a1, a2, a3 = qdd_d[0] + l1 * d1, qdd_d[1] + l2 * d2, qdd_d[2] + l3 * d3
    m1, m2, m3 = mass_diag_s(model, x3)
    c1, c3 = coriolis_times_s(model, x3, v1, v3, r1, r3)
    if printed:  # eq. 5 has no friction term
        f1, f2, f3 = 0.0, 0.0, 0.0
    else:
        f1, f2, f3 = friction_s(model, v1, v2, v3, coulomb)
    return (s1, s2, s3, m1 * a1 + c1 + f1, m2 * a2 + gravity2_s(model) + f2,
            m3 * a3 + c3 + f3)
