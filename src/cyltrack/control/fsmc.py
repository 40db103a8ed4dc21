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
this is the design chosen for it. ṡ is the backward difference of s over one period through a
first-order low-pass of time constant T_f.

======  =====  ================  ==================================================
gain    shape  unit              default (how chosen)
======  =====  ================  ==================================================
lam     (3,)   1/s               (10, 10, 10): as SMC
kd      (3,)   as SMC            (500, 1000, 700): as SMC
k       (3,)   N·m, N            (100, 100, 100): the fuzzy output saturates at 8/9
phi_s   (3,)   rad/s, m/s        (0.05, 0.05, 0.05): full output beyond |s| = 5 ε
phi_sd  (3,)   rad/s², m/s²      (5, 5, 5)
tf      —      s                 0.002
======  =====  ================  ==================================================

diag: s1-s3, u1-u3.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from cyltrack.control.abi import compile_law
from cyltrack.control.base import Controller, Gains, Triple
from cyltrack.control.fuzzy import FuzzyRuleBase, fuzzy_switch
from cyltrack.control.sliding import sliding_terms
from cyltrack.model.params import ArmParameters
from cyltrack.validation import FloatArray

_SCRATCH = 7  # s_prev (3), ṡ_f (3), started flag; then the packed rule base


@dataclass(frozen=True)
class FSMCGains(Gains):
    lam: Triple = (10.0, 10.0, 10.0)
    kd: Triple = (500.0, 1000.0, 700.0)
    k: Triple = (100.0, 100.0, 100.0)
    phi_s: Triple = (0.05, 0.05, 0.05)
    phi_sd: Triple = (5.0, 5.0, 5.0)
    tf: float = 0.002
    _positive: ClassVar[tuple[str, ...]] = ("lam", "phi_s", "phi_sd")
    _nonnegative: ClassVar[tuple[str, ...]] = ("kd", "k", "tf")


G_LAM, G_KD, G_K, G_PHI_S, G_PHI_SD, G_TF = FSMCGains.offsets(
    "lam", "kd", "k", "phi_s", "phi_sd", "tf")


@compile_law
def fsmc_law(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    a = dt / (gains[G_TF] + dt)
    for lane in range(q.shape[1]):
        s1, s2, s3, m1, m2, m3 = sliding_terms(model, gains, G_LAM, q, qd, lane, q_d, qd_d,
                                               qdd_d, False)
        st = state[lane]
        rules = st[_SCRATCH:]
        for j in range(3):
            sj = s1 if j == 0 else (s2 if j == 1 else s3)
            mj = m1 if j == 0 else (m2 if j == 1 else m3)
            if st[6] == 0.0:
                st[3 + j] = 0.0
            else:
                st[3 + j] += a * ((sj - st[j]) / dt - st[3 + j])
            st[j] = sj
            u = fuzzy_switch(sj / gains[G_PHI_S + j], st[3 + j] / gains[G_PHI_SD + j], rules)
            tau_out[j, lane] = mj + gains[G_KD + j] * sj + gains[G_K + j] * u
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
        return np.concatenate([np.zeros(_SCRATCH), FuzzyRuleBase().pack()])
