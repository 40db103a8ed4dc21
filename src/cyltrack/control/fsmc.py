"""Fuzzy sliding-mode control: a 7 × 7 rule table on (s, ṡ) replaces the switching function.

    s = ė + λ e,  e = q_d − q
    τ = M̂ q̈_r + Ĉ(q, q̇) q̇_r + Ĝ + F̂ + K_D s + K · u_f(s/φ_s, ṡ/φ_ṡ)

u_f ∈ [−1, 1] is Mamdani-type inference (product AND, rule strengths summed per output set, then
clipped output sets, max over sets and exact centroid — :mod:`.fuzzy` explains why not min/max:
it makes u non-monotone) over seven triangular sets NB … PB on each normalised input
with the diagonal rule base "output = sat(index(s) + index(ṡ))" (R. Palm, "Robust control by
fuzzy sliding mode", Automatica 30(9), 1994; J. Liu & X. Wang, *Advanced Sliding Mode Control for
Mechanical Systems*, Springer 2011, ch. 9) and exact centroid defuzzification; the engine and its
agreement with scikit-fuzzy are in :mod:`.fuzzy`. The paper names "fuzzy-SMC" without defining it;
this is the design chosen for it.

Why the explicit law is bang-bang on θ1. Explicit (``discretisation = "explicit"``), ṡ is the
backward difference of s over one period through a first-order low-pass of time constant T_f,
and τ is held over the period. At the origin the fuzzy surface has slopes ∂u/∂s_n = ∂u/∂ṡ_n =
1.5 (:func:`surface_slopes`), so the linearised feedback is u = K_D s + K(1.5 s/φ_s + 1.5 ṡ/φ_ṡ):
a gain on s of K_D + 1.5K/φ_s = 3500 N·m·s/rad, dt·3500/M̂11 = 3.3 > 2 at M̂11 = 1.06 kg·m²
(q3 = 0.45 m), and a gain 1.5K/φ_ṡ = 30 N·m·s²/rad on the differenced ṡ, against the same M̂11:
the difference of one sample's s, amplified 28 times. The sampled loop's spectral radius is 12
there (8.8 from the ṡ path alone, 2.3 from the s path alone; :mod:`.sampled`), so θ1 limit-cycles
until the actuator limit clips it: τ1 swings between ±100 N·m (median change 155 N·m per sample on
physical/sinusoid). On q2 and q3 (M̂ = 36.4, 23.7 kg) the radius is 0.94: stable.

The implicit law (default, ``discretisation = "implicit"``). As for SMC (:mod:`.sliding`, after
V. Acary & B. Brogliato, Systems & Control Letters 59, 2010, whose implicit step applies to any
monotone feedback), the feedback is evaluated at the end of the period: per joint with the
nominal inertia, h the period, and ṡ taken as the step's own (s_{k+1} − s_k)/h,

    a s_{k+1} + b u_f(s_{k+1}/φ_s, (s_{k+1} − s_k)/(h φ_ṡ)) = s_k,   a = 1 + h K_D/M̂, b = h K/M̂,

and τ = τ_m + K_D s_{k+1} + K u_f(…) (= τ_m + (M̂/h)(s_k − s_{k+1})). u_f is continuous and
non-decreasing in both inputs, so the left side increases strictly in s_{k+1}, and it is ≤ s_k at
0 and ≥ s_k at s_k: one root, between 0 and s_k (:func:`implicit_fuzzy_step`). So s_{k+1} has the
sign of s_k and is smaller: no overshoot, no limit cycle, at any period; the filter T_f is not
used. Linearised at 0 the step keeps 1 − ∂s_{k+1}/∂s_k = 0.10 on θ1 at dt = 1 ms: the
differenced-ṡ input now acts as the inertia it is in continuous time, (M̂ + 1.5K/φ_ṡ) ṡ =
−(K_D + 1.5K/φ_s) s.

==============  =====  ============  ==================================================
gain            shape  unit          default (how chosen)
==============  =====  ============  ==================================================
lam             (3,)   1/s           (10, 10, 10): as SMC
kd              (3,)   as SMC        (500, 1000, 700): as SMC
k               (3,)   N·m, N        (100, 100, 100): the fuzzy output saturates at 8/9
phi_s           (3,)   rad/s, m/s    (0.05, 0.05, 0.05): full output beyond |s| = 5 ε
phi_sd          (3,)   rad/s², m/s²  (5, 5, 5)
tf              —      s             0.002 (explicit only)
discretisation  —      —             "implicit", by the rule of ``python
                                     benchmarks/tune_discrete.py compare`` (the lower
                                     median |Δτ| on physical/sinusoid): there (0.049,
                                     0.96, 0.55) against (155, 0.96, 0.41) explicit,
                                     RMSE over t ≥ 1 s (3.8e-5, 1.9e-5, 1.9e-5) against
                                     (2.5e-3, 9.9e-6, 5.0e-6). On physical/mismatch
                                     (RMSE over 10-20 s) (4.4e-3, 1.1e-2, 3.7e-3)
                                     against (1.8e-3, 5.7e-3, 1.8e-3) (figures with
                                     the sample hold)
hold            —      —             "midpoint", as SMC (:mod:`.sliding`), by the same
                                     rule: on physical/sinusoid medians within 1 %,
                                     RMSE over t ≥ 1 s (1.1e-6, 4.5e-7, 5.7e-7)
                                     against (3.8e-5, 1.9e-5, 1.9e-5) with ``sample``
                                     (the implicit fuzzy step is not deadbeat, so the
                                     hold's drift builds up in s); the memory follows
                                     the started flag in the state
==============  =====  ============  ==================================================

diag: s1-s3, u1-u3.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, cast

import numpy as np
from numba import njit

from cyltrack.control import sampled
from cyltrack.control.abi import NO_REFCOUNT, compile_law, constants_at, require_constants
from cyltrack.control.base import Controller, Gains, Triple
from cyltrack.control.fuzzy import FZ_N, FuzzyRuleBase, fuzzy_switch, rule_base_size
from cyltrack.control.sliding import DISCRETISATIONS, HOLDS, hold_lane, sliding_terms
from cyltrack.model.dynamics import mass_diag_s
from cyltrack.model.params import ArmParameters
from cyltrack.validation import FloatArray

#: the state: s_prev (3), ṡ_f (3), started flag, the hold's memory τ_m,k−1 (3,
#: :func:`.sliding.hold_lane`). The packed rule base is a constant every lane shares: it follows
#: the packed gains (:meth:`FSMC.constants`, at :data:`G_CONSTANTS`)
S_HOLD = 7
_SCRATCH = 10


@dataclass(frozen=True)
class FSMCGains(Gains):
    lam: Triple = (10.0, 10.0, 10.0)
    kd: Triple = (500.0, 1000.0, 700.0)
    k: Triple = (100.0, 100.0, 100.0)
    phi_s: Triple = (0.05, 0.05, 0.05)
    phi_sd: Triple = (5.0, 5.0, 5.0)
    tf: float = 0.002
    discretisation: str = "implicit"
    hold: str = "midpoint"
    _positive: ClassVar[tuple[str, ...]] = ("lam", "phi_s", "phi_sd")
    _nonnegative: ClassVar[tuple[str, ...]] = ("kd", "k", "tf")
    _choices: ClassVar[dict[str, tuple[str, ...]]] = {"discretisation": DISCRETISATIONS,
                                                      "hold": HOLDS}


#: where the rule base (FuzzyRuleBase.pack()) starts in ``law_gains()``
G_CONSTANTS = constants_at(FSMCGains.packed_size())
G_LAM, G_KD, G_K, G_PHI_S, G_PHI_SD, G_TF, G_DISCRETISATION, G_HOLD = FSMCGains.offsets(
    "lam", "kd", "k", "phi_s", "phi_sd", "tf", "discretisation", "hold")


@njit(cache=True, inline="always")
def _residual(x, s, a, b, inv_s, inv_d, rules):
    return a * x + b * fuzzy_switch(x * inv_s, (x - s) * inv_d, rules) - s


@njit(cache=True, **NO_REFCOUNT)
def implicit_fuzzy_step(s, a, b, inv_s, inv_d, rules):
    """(s_{k+1}, u_f) of the implicit fuzzy step: the root x of
    F(x) = a x + b u_f(x/φ_s, (x − s_k)/(h φ_ṡ)) − s_k, with a = 1 + h K_D/M̂, b = h K/M̂,
    ``inv_s`` = 1/φ_s, ``inv_d`` = 1/(h φ_ṡ) (module docstring). F increases strictly and
    F(0)·F(s_k) ≤ 0, so the root lies between 0 and s_k; found by the Illinois variant of regula
    falsi (M. Dowell & P. Jarratt, "A modified regula falsi method for computing the root of an
    equation", BIT 11, 1971), which keeps the bracket and converges superlinearly, to a bracket
    of 1e-15 |s_k|. A NaN s_k gives NaN."""
    if math.isnan(s):
        return s, s
    if s == 0.0 or b <= 0.0:
        x = s / a
        return x, fuzzy_switch(x * inv_s, (x - s) * inv_d, rules)
    lo, hi = (0.0, s) if s > 0.0 else (s, 0.0)
    f_lo = _residual(lo, s, a, b, inv_s, inv_d, rules)
    f_hi = _residual(hi, s, a, b, inv_s, inv_d, rules)
    tol = 1e-15 * abs(s)
    if f_lo >= 0.0:
        hi = lo
    elif f_hi <= 0.0:
        lo = hi
    side = 0
    for _ in range(200):
        if hi - lo <= tol:
            break
        x = hi - f_hi * (hi - lo) / (f_hi - f_lo)
        if not lo < x < hi:
            x = 0.5 * (lo + hi)
            if not lo < x < hi:
                break
        fx = _residual(x, s, a, b, inv_s, inv_d, rules)
        if fx == 0.0:
            lo = hi = x
            break
        if fx < 0.0:
            lo, f_lo = x, fx
            if side == -1:  # the same end moved twice: halve the other's weight (Illinois)
                f_hi *= 0.5
            side = -1
        else:
            hi, f_hi = x, fx
            if side == 1:
                f_lo *= 0.5
            side = 1
    x = 0.5 * (lo + hi)
    return x, fuzzy_switch(x * inv_s, (x - s) * inv_d, rules)


@compile_law
def fsmc_law(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    a = dt / (gains[G_TF] + dt)
    implicit = int(gains[G_DISCRETISATION]) == 1
    hold = int(gains[G_HOLD]) == 1
    require_constants(gains, G_CONSTANTS, FZ_N + 1)  # the rule base's size, then all of it
    rules = gains[G_CONSTANTS:]
    require_constants(gains, G_CONSTANTS, rule_base_size(int(rules[FZ_N])))
    for lane in range(q.shape[1]):
        s1, s2, s3, m1, m2, m3 = sliding_terms(model, gains, G_LAM, q, qd, lane, q_d, qd_d,
                                               qdd_d, False)
        if hold:
            m1, m2, m3 = hold_lane(state, S_HOLD, lane, m1, m2, m3)
        M1, M2, M3 = mass_diag_s(model, q[2, lane])
        st = state[lane]
        for j in range(3):
            sj = s1 if j == 0 else (s2 if j == 1 else s3)
            mj = m1 if j == 0 else (m2 if j == 1 else m3)
            kd, k = gains[G_KD + j], gains[G_K + j]
            if st[6] == 0.0:
                st[3 + j] = 0.0
            else:
                st[3 + j] += a * ((sj - st[j]) / dt - st[3 + j])
            st[j] = sj
            if implicit:
                mu = dt / (M1 if j == 0 else (M2 if j == 1 else M3))
                s_next, u = implicit_fuzzy_step(sj, 1.0 + mu * kd, mu * k,
                                                1.0 / gains[G_PHI_S + j],
                                                1.0 / (dt * gains[G_PHI_SD + j]), rules)
                tau_out[j, lane] = mj + kd * s_next + k * u
            else:
                u = fuzzy_switch(sj / gains[G_PHI_S + j], st[3 + j] / gains[G_PHI_SD + j],
                                 rules)
                tau_out[j, lane] = mj + kd * sj + k * u
            diag[j, lane] = sj
            diag[3 + j, lane] = u
        st[6] = 1.0


class FSMC(Controller):
    """Fuzzy SMC (see the module docstring)."""

    name = "fsmc"
    gains_type = FSMCGains
    law = staticmethod(fsmc_law)
    delta_form = "corrected"
    diag_names = ("s1", "s2", "s3", "u1", "u2", "u3")

    def initial_state(self, model: ArmParameters, dt: float) -> FloatArray:
        scratch = np.zeros(_SCRATCH)
        scratch[S_HOLD:S_HOLD + 3] = np.nan  # no sample before the first (sliding.held)
        return scratch

    def constants(self) -> FloatArray:
        """The packed rule base (:class:`~cyltrack.control.fuzzy.FuzzyRuleBase`), which every
        lane reads."""
        return FuzzyRuleBase().pack()

    def sampled_data_check(self, nominal: ArmParameters, dt: float, *,
                           q_min: Sequence[float] | None = None,
                           q_max: Sequence[float] | None = None) -> list[sampled.SampledDataRecord]:
        """Explicit: the spectral radius of the loop linearised at s = 0 with its backward
        difference and low-pass (:func:`cyltrack.control.sampled.fsmc_matrix`), bound 1.
        Implicit: 1 − ∂s_{k+1}/∂s_k at 0 (:func:`~cyltrack.control.sampled.fsmc_implicit_number`),
        bound 2. Both with the rule base's slopes at the origin (:func:`surface_slopes`)."""
        g = cast(FSMCGains, self.gains)
        h = sampled.positive_dt(dt)
        u1, u2 = surface_slopes(FuzzyRuleBase())
        if g.discretisation == "explicit":
            return sampled.spectral_records(
                self.name, nominal, h,
                lambda j, m: sampled.fsmc_matrix(h, m, g.kd[j], g.k[j], g.phi_s[j], g.phi_sd[j],
                                                 g.tf, u1, u2), q_min, q_max)
        rng = sampled.inertia_range(nominal, q_min, q_max)
        out = []
        for j in range(3):
            value = max(sampled.fsmc_implicit_number(h, float(m), g.kd[j], g.k[j], g.phi_s[j],
                                                     g.phi_sd[j], u1, u2)
                        for m in np.linspace(rng[j, 0], rng[j, 1], sampled.GRID))
            out.append(sampled.SampledDataRecord(self.name, j + 1, value,
                                                 sampled.FIRST_ORDER_BOUND,
                                                 sampled.IMPLICIT_FIRST_ORDER))
        return out


def surface_slopes(rule_base: FuzzyRuleBase, delta: float = 1e-9) -> tuple[float, float]:
    """(∂u/∂s_n, ∂u/∂ṡ_n) of the fuzzy surface at the origin, the larger one-sided difference
    quotient at ±``delta`` (1.5 and 1.5 for the default sets and table)."""
    p = rule_base.pack()
    u1 = max(fuzzy_switch(delta, 0.0, p), -fuzzy_switch(-delta, 0.0, p)) / delta
    u2 = max(fuzzy_switch(0.0, delta, p), -fuzzy_switch(0.0, -delta, p)) / delta
    return float(u1), float(u2)
