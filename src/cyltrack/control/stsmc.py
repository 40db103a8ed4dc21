"""Super-twisting sliding-mode control (Levant's second-order sliding mode) on the same surface.

    s  = ė + λ e,  e = q_d − q
    τ  = M̂ q̈_r + Ĉ(q, q̇) q̇_r + Ĝ + F̂ + K_D s + k1 |s|^½ sgn(s) + v,   v̇ = k2 sgn(s)

The discontinuity is hidden in the integral v, so τ is continuous (A. Levant, "Sliding order and
sliding accuracy in sliding mode control", Int. J. Control 58(6), 1993; "Higher-order sliding
modes, differentiation and output-feedback control", Int. J. Control 76(9-10), 2003). The signs
follow this package's convention (terms with the sign of s drive s to zero).

Discretisation (``discretisation``). ``explicit``: τ from s_k, then v⁺ = v + dt k2 sgn(s_k);
sampled, s stays in a band of width O(dt²) (Levant 1993) but sgn(s_k) flips from sample to
sample there, so v, and τ, step by dt·k2 every period (τ's variation ≈ k2 per second).
``implicit`` (the default; B. Brogliato, A. Polyakov & D. Efimov, "The implicit discretization of
the supertwisting sliding-mode control algorithm", IEEE TAC 65(8), 2020): per joint with the
nominal M̂_jj, the nominal error dynamics M̂ ṡ = −K_D s − k1|s|^½ σ − v, v̇ = k2 σ taken at the
end of the period,

    s_{k+1} = s_k − μ (K_D s_{k+1} + k1 |s_{k+1}|^½ σ + v_{k+1}),   v_{k+1} = v_k + h k2 σ,
    σ ∈ Sgn(s_{k+1}),   μ = h/M̂,

i.e. a s_{k+1} + c |s_{k+1}|^½ σ + b σ = x with a = 1 + μ K_D, c = μ k1, b = μ h k2,
x = s_k − μ v_k. Then |x| ≤ b gives s_{k+1} = 0, σ = x/b (inside the band), and |x| > b gives
σ = sgn x and s_{k+1} = σ r², r = |s_{k+1}|^½ > 0 the root of a r² + c r = |x| − b. The law
commands K_D s_{k+1} + k1 r σ + v_{k+1} (= (M̂/h)(s_k − s_{k+1})) and keeps v_{k+1}. Inside the
band v_{k+1} = M̂ s_k/h: the step is deadbeat and v no longer accumulates, so the torque the step
does not predict (Δ) leaves s = O(h) instead of the explicit scheme's O(h²): chattering-free, at
the cost of the super-twisting's accuracy under a model error (figures below).

Gains from Levant's conditions with M̂. Divided by M̂, the loop is ṡ = −(k1/M̂)|s|^½ sgn s + w,
ẇ = −(k2/M̂) sgn s + Δ̇/M̂ (the K_D s term, and Ṁ for θ1, left out): Levant's super-twisting with
gains k1/M̂, k2/M̂ and perturbation rate C = L/M̂, |Δ̇| ≤ L. His recommended α = 1.1 C, λ = 1.5 C^½
(A. Levant, "Robust exact differentiation via sliding mode technique", Automatica 34(3), 1998;
his sufficient condition α > C, λ² ≥ 4C(α + C)/(α − C) asks for λ ≥ 9.2 C^½ at α = 1.1 C) give
k2 = 1.1 L (independent of M̂) and k1 = 1.5 (L M̂)^½, with M̂_jj at its largest over the
workspace. L is the largest |Δ̇| of physical/mismatch after its start, (4195, 11387, 12087) at
0.1 ms, rounded up to (4200, 11400, 12200) N·m/s, N/s: the smoothed Coulomb friction crossing
zero velocity. Rerun: ``python benchmarks/tune_discrete.py levant``.

==============  =====  ================  ======================================================
gain            shape  unit              default (how chosen)
==============  =====  ================  ======================================================
lam             (3,)   1/s               (10, 10, 10): as SMC
kd              (3,)   N·m·s/rad, N·s/m  (500, 1000, 700): as SMC, so the twisting terms are
                                         the only difference
k1              (3,)   torque/√(m/s)     (235, 966, 807): 1.5 (L max M̂_jj)^½ with max M̂_jj =
                                         (5.868, 36.367, 23.735) (above); the former
                                         (20, 150, 100) was 1.5 L^½ without M̂
k2              (3,)   torque/s          (4620, 12540, 13420): 1.1 L
discretisation  —      —                 "implicit", by the rule of ``python
                                         benchmarks/tune_discrete.py compare`` (the lower
                                         median |Δτ| on physical/sinusoid): there (0.049, 0.94,
                                         0.53) against (37, 13, 13) explicit, RMSE over t ≥ 1 s
                                         (3.1e-6, 9.0e-7, 1.0e-6) against (1.1e-4, 8.6e-7,
                                         1.0e-6). On physical/mismatch (RMSE over 10-20 s) the
                                         explicit scheme tracks better on q2, q3, (2.2e-4,
                                         1.1e-6, 1.4e-6) against (8.4e-4, 3.3e-4, 2.0e-4),
                                         with τ varying (22e3, 12e3, 12e3) against (353,
                                         1322, 947) per second (figures with the sample hold)
hold            —      —                 "midpoint", as SMC (:mod:`.sliding`), by the same
                                         rule: on physical/sinusoid medians within 1 %, RMSE
                                         over t ≥ 1 s (1.0e-6, 2.7e-7, 2.0e-7) against
                                         (3.1e-6, 9.0e-7, 1.0e-6) with ``sample``; the
                                         memory follows v in the state
==============  =====  ================  ======================================================

diag: s1-s3, v1-v3.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, cast

import numpy as np
from numba import njit

from cyltrack.control import sampled
from cyltrack.control.abi import compile_law
from cyltrack.control.base import Controller, Gains, Triple
from cyltrack.control.sliding import (
    DISCRETISATIONS,
    HOLDS,
    hold_lane,
    hold_memory,
    sliding_terms,
)
from cyltrack.model.dynamics import mass_diag_s
from cyltrack.model.params import ArmParameters
from cyltrack.validation import FloatArray


@dataclass(frozen=True)
class STSMCGains(Gains):
    lam: Triple = (10.0, 10.0, 10.0)
    kd: Triple = (500.0, 1000.0, 700.0)
    k1: Triple = (235.0, 966.0, 807.0)
    k2: Triple = (4620.0, 12540.0, 13420.0)
    discretisation: str = "implicit"
    hold: str = "midpoint"
    _positive: ClassVar[tuple[str, ...]] = ("lam",)
    _nonnegative: ClassVar[tuple[str, ...]] = ("kd", "k1", "k2")
    _choices: ClassVar[dict[str, tuple[str, ...]]] = {"discretisation": DISCRETISATIONS,
                                                      "hold": HOLDS}


G_LAM, G_KD, G_K1, G_K2, G_DISCRETISATION, G_HOLD = STSMCGains.offsets(
    "lam", "kd", "k1", "k2", "discretisation", "hold")
#: where the state's blocks sit: v (3), then the hold's memory (sliding.hold_memory)
S_V, S_HOLD = 0, 3


@njit(cache=True, inline="always")
def implicit_twisting_step(s, v, h, mu, kd, k1, k2):
    """(s_{k+1}, σ, v_{k+1}) of the implicit super-twisting step (module docstring) with h the
    period and μ = h/M̂: s_{k+1} = s_k − μ (K_D s_{k+1} + k1 |s_{k+1}|^½ σ + v_{k+1}),
    v_{k+1} = v_k + h k2 σ, σ ∈ Sgn(s_{k+1}). A NaN input gives NaN."""
    a = 1.0 + mu * kd
    c = mu * k1
    b = mu * h * k2
    x = s - mu * v
    ax = abs(x)
    if ax <= b:  # inside the band: s_{k+1} = 0 and σ = x/b ∈ [−1, 1]
        sigma = x / b if b > 0.0 else 0.0
        return 0.0, sigma, v + h * k2 * sigma
    g = 1.0 if x > 0.0 else (-1.0 if x < 0.0 else x)
    d = ax - b
    # r = |s_{k+1}|^½ > 0 solves a r² + c r = d; the form without cancellation
    r = 2.0 * d / (c + math.sqrt(c * c + 4.0 * a * d))
    return g * (r * r), g, v + h * k2 * g


@compile_law
def stsmc_law(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    implicit = int(gains[G_DISCRETISATION]) == 1
    hold = int(gains[G_HOLD]) == 1
    for lane in range(q.shape[1]):
        s1, s2, s3, m1, m2, m3 = sliding_terms(model, gains, G_LAM, q, qd, lane, q_d, qd_d,
                                               qdd_d, False)
        if hold:
            m1, m2, m3 = hold_lane(state, S_HOLD, lane, m1, m2, m3)
        M1, M2, M3 = mass_diag_s(model, q[2, lane])
        for j in range(3):
            sj = s1 if j == 0 else (s2 if j == 1 else s3)
            mj = m1 if j == 0 else (m2 if j == 1 else m3)
            v = state[lane, S_V + j]
            kd, k1, k2 = gains[G_KD + j], gains[G_K1 + j], gains[G_K2 + j]
            diag[j, lane] = sj
            diag[3 + j, lane] = v
            if implicit:
                Mj = M1 if j == 0 else (M2 if j == 1 else M3)
                s_next, sigma, v_next = implicit_twisting_step(sj, v, dt, dt / Mj, kd, k1, k2)
                tau_out[j, lane] = (mj + kd * s_next + k1 * math.sqrt(abs(s_next)) * sigma
                                    + v_next)
                state[lane, S_V + j] = v_next
            else:
                sg = 1.0 if sj > 0.0 else (-1.0 if sj < 0.0 else 0.0)
                tau_out[j, lane] = mj + kd * sj + k1 * math.sqrt(abs(sj)) * sg + v
                state[lane, S_V + j] = v + dt * k2 * sg


class STSMC(Controller):
    """Super-twisting SMC (see the module docstring)."""

    name = "stsmc"
    gains_type = STSMCGains
    law = staticmethod(stsmc_law)
    delta_form = "corrected"
    diag_names = ("s1", "s2", "s3", "v1", "v2", "v3")

    def initial_state(self, model: ArmParameters, dt: float) -> FloatArray:
        return np.concatenate([np.zeros(3), hold_memory(self.gains.hold)])  # type: ignore[attr-defined]

    def sampled_data_check(self, nominal: ArmParameters, dt: float, *,
                           q_min: Sequence[float] | None = None,
                           q_max: Sequence[float] | None = None) -> list[sampled.SampledDataRecord]:
        """Explicit: dt·K_D/min M̂_jj, the linear term's number, bound 2 (the twisting terms
        have none, :mod:`cyltrack.control.sampled`). Implicit: 1 − ∂s_{k+1}/∂s_k at 0, bound 2
        (1, deadbeat inside the band, with a twisting gain)."""
        g = cast(STSMCGains, self.gains)
        implicit = g.discretisation == "implicit"
        h = sampled.positive_dt(dt)
        m = sampled.inertia_range(nominal, q_min, q_max)
        out = []
        for j in range(3):
            twisting = g.k1[j] > 0.0 or g.k2[j] > 0.0
            value = sampled.first_order_number(h, g.kd[j], m[j, 0],
                                               implicit, twisting)
            out.append(sampled.SampledDataRecord(
                self.name, j + 1, value, sampled.FIRST_ORDER_BOUND,
                sampled.IMPLICIT_FIRST_ORDER if implicit else
                "dt·K_D/min M̂_jj over the workspace (the linear term; k1|s|^½ sgn s has no "
                "linearisation at 0); stable iff below 2"))
        return out
