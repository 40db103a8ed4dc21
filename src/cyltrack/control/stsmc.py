"""Super-twisting sliding-mode control (Levant's second-order sliding mode) on the same surface.

    s  = ė + λ e,  e = q_d − q
    τ  = M̂ q̈_r + Ĉ(q, q̇) q̇_r + Ĝ + F̂ + K_D s + k1 |s|^½ sgn(s) + v,   v̇ = k2 sgn(s)

The discontinuity is hidden in the integral v, so τ is continuous (A. Levant, "Sliding order and
sliding accuracy in sliding mode control", Int. J. Control 58(6), 1993; "Higher-order sliding
modes, differentiation and output-feedback control", Int. J. Control 76(9-10), 2003). The signs
follow this package's convention (terms with the sign of s drive s to zero); v is integrated by
explicit Euler at the control period.

=====  =====  ================  ==============================================================
gain   shape  unit              default (how chosen)
=====  =====  ================  ==============================================================
lam    (3,)   1/s               (10, 10, 10): as SMC
kd     (3,)   N·m·s/rad, N·s/m  (500, 1000, 700): as SMC, so the twisting terms are the only
                                difference
k1     (3,)   torque/√(m/s)     (20, 150, 100): Levant's k1 ≈ 1.5 √L with L ≈ (200, 10⁴, 4·10³)
                                the bound on |Δ̇| seen on the mismatch case
k2     (3,)   torque/s          (220, 11000, 4400): k2 ≈ 1.1 L
=====  =====  ================  ==============================================================

diag: s1-s3, v1-v3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from cyltrack.control.abi import compile_law
from cyltrack.control.base import Controller, Gains, Triple
from cyltrack.control.sliding import sliding_terms
from cyltrack.model.params import ArmParameters
from cyltrack.validation import FloatArray


@dataclass(frozen=True)
class STSMCGains(Gains):
    lam: Triple = (10.0, 10.0, 10.0)
    kd: Triple = (500.0, 1000.0, 700.0)
    k1: Triple = (20.0, 150.0, 100.0)
    k2: Triple = (220.0, 11000.0, 4400.0)
    _positive: ClassVar[tuple[str, ...]] = ("lam",)
    _nonnegative: ClassVar[tuple[str, ...]] = ("kd", "k1", "k2")


G_LAM, G_KD, G_K1, G_K2 = STSMCGains.offsets("lam", "kd", "k1", "k2")


@compile_law
def stsmc_law(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    for lane in range(q.shape[1]):
        s1, s2, s3, m1, m2, m3 = sliding_terms(model, gains, G_LAM, q, qd, lane, q_d, qd_d,
                                               qdd_d, False)
        for j in range(3):
            sj = s1 if j == 0 else (s2 if j == 1 else s3)
            mj = m1 if j == 0 else (m2 if j == 1 else m3)
            sg = 1.0 if sj > 0.0 else (-1.0 if sj < 0.0 else 0.0)
            v = state[lane, j]
            tau_out[j, lane] = (mj + gains[G_KD + j] * sj
                                + gains[G_K1 + j] * math.sqrt(abs(sj)) * sg + v)
            diag[j, lane] = sj
            diag[3 + j, lane] = v
            state[lane, j] = v + dt * gains[G_K2 + j] * sg


class STSMC(Controller):
    """Super-twisting SMC (see the module docstring)."""

    name = "stsmc"
    gains_type = STSMCGains
    law = staticmethod(stsmc_law)
    delta_form = "corrected"
    diag_names = ("s1", "s2", "s3", "v1", "v2", "v3")

    def initial_state(self, model: ArmParameters, dt: float) -> FloatArray:
        return np.zeros(3)
