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

Discretisation (:data:`DISCRETISATIONS`): ``explicit`` evaluates K_D s + K·sw(s) at the sampled
s_k and holds it for the period. ``implicit`` evaluates it at s_{k+1} predicted by the implicit
(backward) Euler step of the nominal sliding dynamics, per joint with the nominal inertia M̂_jj
(V. Acary & B. Brogliato, "Implicit Euler numerical scheme and chattering-free implementation of
sliding mode systems", Systems & Control Letters 59, 2010, 284-293; V. Acary, B. Brogliato &
Y. Orlov, "Chattering-free digital sliding-mode control with state observer and disturbance
rejection", IEEE TAC 57(5), 2012, 1087-1101). With u = K_D s + K sw(s) the feedback part of τ,
the nominal error dynamics are M̂ ṡ = −u (the skew C s coupling and Δ left out), and the
implicit step over the period h is

    s_{k+1} = s_k − (h/M̂) (K_D s_{k+1} + K σ),   σ ∈ sw(s_{k+1}),

i.e. a s_{k+1} + b σ = s_k with a = 1 + h K_D/M̂, b = h K/M̂. The law commands
u_k = K_D s_{k+1} + K σ (equal to (M̂/h)(s_k − s_{k+1})), and the plant, driven by u_k held over
the period, lands on s_{k+1} when the model is exact. For ``sign`` the switch is the set-valued
Sgn (Sgn(0) = [−1, 1]) and the step has the closed form

    |s_k| ≤ b:  s_{k+1} = 0,  σ = s_k / b                    (inside the band: σ ∈ [−1, 1])
    |s_k| > b:  s_{k+1} = (s_k − b sgn s_k)/a,  σ = sgn s_k   (outside: same sign as s_k)

that is, σ = proj_[−1,1](s_k/b) = proj_[−1,1](M̂ s_k/(h K)) in both cases, and s_{k+1} = (s_k −
bσ)/a. Inside the band the law is the deadbeat u = M̂ s_k/h: no switching from sample to sample,
hence no numerical chattering, and a bounded disturbance |Δ| < K leaves |s| = O(h) (Acary,
Brogliato & Orlov 2012). The continuous switches are single-valued and increasing, so the
step has one root for each: ``sat`` in closed form (linear inside aε + b), ``ratio`` the positive
root of a r² + (aε + b − |s_k|) r − ε|s_k| = 0 for r = |s_{k+1}|, ``tanh`` by Newton's method
(f(r) = a r + b tanh(r/ε) − |s_k| is concave on r ≥ 0, so the iterates from r₀ = |s_k|/a reach
the root from below after one step and increase monotonically to it).

Hold (:data:`HOLDS`): the law's torque is held over the period (a zero-order hold) while the
torque the model asks for, τ_m(t), moves with the state and the reference. Over one period the
sliding dynamics then see the integral of τ_m(t) − τ_m,k, about τ̇_m h²/2, which the step above
does not predict: the deadbeat step leaves |s| ≈ |τ̇_m| h²/(2M̂) at every sample, a tracking
error of order h² (on ``physical/sinusoid``, 3.1e-6 rad RMS on θ1 after 1 s at h = 1 ms).
``sample`` holds τ_m,k, as printed; ``midpoint`` holds τ_m,k + ½(τ_m,k − τ_m,k−1), the model
torque extrapolated to the middle of the hold from the last two samples, whose integral over the
period matches τ_m(t)'s to first order in h: the hold acts as a delay of h/2 (K. J. Åström & B.
Wittenmark, *Computer-Controlled Systems*, 3rd ed., Prentice Hall 1997, ch. 8), and this takes
the delay out of the model's part of the command; what is left stays of order h², 2-50× smaller
there (1.1e-6 rad on θ1; ``tests/test_discrete.py`` checks the orders). It needs τ_m,k−1, three
numbers of the law's state (NaN before the first period, which is held as ``sample``). The
feedback part is not extrapolated: the implicit step already commands what lands s on its target
at the end of the period. The extrapolation assumes one call a period, at the period the law is
given: a law evaluated in continuous time (from an ODE solver's stages) wants ``sample``. τ_m
depends on the measured q̇, so the difference passes measurement noise (scaled by ½ λ M̂ against
the deadbeat feedback's M̂/h: a few per cent more variation of τ on ``physical/noise``).

These are scalar, inlined functions: a control law runs every period inside the compiled loop,
and temporary arrays or array views there cost more than the arithmetic.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from cyltrack.control.abi import fixed_tuple
from cyltrack.model.dynamics import coriolis_times_s, friction_s, gravity2_s, mass_diag_s
from cyltrack.model.params import P_SIZE
from cyltrack.validation import FloatArray

SWITCHES = ("sign", "ratio", "sat", "tanh")
#: how K_D s + K sw(s) is evaluated in the sampled loop (module docstring); packed as the index
DISCRETISATIONS = ("explicit", "implicit")
#: how the model torque τ_m is held over the period (module docstring); packed as the index
HOLDS = ("sample", "midpoint")


def switch_slope(switch_name: str, eps: float) -> float:
    """sw'(0), the slope of the switching function at s = 0: 1/ε for ``ratio``, ``sat`` and
    ``tanh``; ``sign`` has an infinite one (it jumps at 0)."""
    if switch_name == "sign":
        return math.inf
    if switch_name in ("ratio", "sat", "tanh"):
        return 1.0 / eps
    raise ValueError(f"switch: must be one of {list(SWITCHES)}, got {switch_name!r}")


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
def implicit_step(s, kind, eps, a, b):
    """(s_{k+1}, σ): the root of a s_{k+1} + b σ = s_k with σ ∈ sw(s_{k+1}) (module docstring),
    a = 1 + h K_D/M̂ ≥ 1, b = h K/M̂ ≥ 0. For ``sign`` σ ∈ Sgn(s_{k+1}): s_{k+1} = 0 exactly
    and σ = s_k/b inside the band |s_k| ≤ b. Odd in s_k; a NaN s_k gives NaN."""
    k = int(kind)
    x = abs(s)
    g = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    if math.isnan(s):
        return s, s
    if b <= 0.0:  # no switching gain: only the linear term, s_{k+1} = s_k / a
        r = x / a
        if k == 0:
            return g * r, g
        return g * r, switch(g * r, kind, eps)
    if k == 0:
        if x <= b:
            return 0.0, s / b
        return g * ((x - b) / a), g
    if k == 2:
        if x <= a * eps + b:
            r = x * eps / (a * eps + b)
            return g * r, g * (r / eps)
        return g * ((x - b) / a), g
    if k == 1:
        # a r² + B r − ε x = 0, r ≥ 0; the form without cancellation for either sign of B
        B = a * eps + b - x
        root = math.sqrt(B * B + 4.0 * a * eps * x)
        r = 2.0 * eps * x / (B + root) if B > 0.0 else (root - B) / (2.0 * a)
        return g * r, g * (r / (eps + r))
    # tanh: Newton on f(r) = a r + b tanh(r/ε) − x from r = x/a (module docstring)
    r = x / a
    for it in range(60):
        th = math.tanh(r / eps)
        f = a * r + b * th - x
        nxt = r - f / (a + (b / eps) * (1.0 - th * th))
        if it > 0 and nxt <= r:  # from below, the iterates only increase: stop when they don't
            break
        r = nxt if nxt > 0.0 else 0.0
    return g * r, g * math.tanh(r / eps)


@njit(cache=True, inline="always")
def implicit_feedback(s, kind, eps, k, kd, h_over_m):
    """u_k = K_D s_{k+1} + K σ of the implicit step (:func:`implicit_step`) with h/M̂ =
    ``h_over_m``: the feedback torque the implicit discretisation commands for the period."""
    s1, sigma = implicit_step(s, kind, eps, 1.0 + h_over_m * kd, h_over_m * k)
    return kd * s1 + k * sigma


@njit(cache=True, inline="always")
def implicit_sign_feedback(s, k, kd, h_over_m):
    """:func:`implicit_feedback` for ``sign``, written with selects instead of branches so that
    a loop over lanes vectorises: the same IEEE operations as :func:`implicit_step`'s ``sign``
    case on each path, so the same bits. With b = h K/M̂ > 0 and |s_k| ≤ b: s_{k+1} = 0 and
    σ = s_k/b; otherwise s_{k+1} = sgn(s_k)(|s_k| − b)/a and σ = sgn(s_k) (b = 0: s_k/a, as
    ``implicit_step``'s no-switching case, since |s_k| − 0 = |s_k|). A NaN s_k gives NaN."""
    a = 1.0 + h_over_m * kd
    b = h_over_m * k
    x = abs(s)
    g = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    inside = (x <= b) & (b > 0.0)
    s1 = 0.0 if inside else g * ((x - b) / a)
    sigma = s / b if inside else g
    return kd * s1 + k * sigma


@njit(cache=True, inline="always")
def held(m, prev):
    """The model torque the ``midpoint`` hold commands, m + ½(m − prev), from this sample's τ_m
    (``m``) and the last one's (``prev``); m itself when ``prev`` is NaN (the first period)."""
    return m + 0.5 * (m - prev) if prev == prev else m


@njit(cache=True, inline="always")
def hold_lane(state, o_mem, lane, m1, m2, m3):
    """The held model torques of lane ``lane`` (:func:`held`), the last sample's τ_m read from
    ``state[lane, o_mem : o_mem + 3]`` and this sample's written there."""
    p1, p2, p3 = state[lane, o_mem], state[lane, o_mem + 1], state[lane, o_mem + 2]
    state[lane, o_mem], state[lane, o_mem + 1], state[lane, o_mem + 2] = m1, m2, m3
    return held(m1, p1), held(m2, p2), held(m3, p3)


#: the width of the hold's state block: three values padded to a cache line of doubles, so that
#: a law's state rows that were whole cache lines (the network's) stay so (engine.aligned_rows)
HOLD_WIDTH = 8


def hold_memory(hold: str) -> FloatArray:
    """The initial memory of the hold ``hold`` (a gains' ``hold``): for ``midpoint`` the state
    block :func:`hold_lane` reads, three NaN (no sample yet) and padding to :data:`HOLD_WIDTH`;
    none for ``sample``."""
    if hold != "midpoint":
        return np.zeros(0)
    out = np.zeros(HOLD_WIDTH)
    out[:3] = np.nan
    return out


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
