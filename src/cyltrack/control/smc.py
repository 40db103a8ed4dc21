"""Sliding-mode control, corrected (the paper's eqs. 3-7 in the Slotine-Li form).

    s = ė + λ e,   e = q_d − q                                           (eq. 3)
    τ = M̂ q̈_r + Ĉ(q, q̇) q̇_r + Ĝ + F̂  +  K_D s  +  K · sw(s)            (eqs. 4-7, corrected)
    q̇_r = q̇_d + λ e,  q̈_r = q̈_d + λ ė

so that, on an exact model, M ṡ + C s = −K_D s − K sw(s) and V = ½ sᵀ M s has
V̇ = −sᵀ K_D s − Σ K_i s_i sw(s_i) ≤ 0 (Ṁ − 2C skew). sw is selectable: ``sign``; ``ratio``
s/(ε+|s|) (the paper's eq. 7); ``sat`` sat(s/ε); ``tanh`` tanh(s/ε). The printed eqs. 5-6 have
the opposite sign on the switching term and no λ terms (PAPER_NOTES §3; :mod:`.smc_paper`).
Reference: J.-J. E. Slotine & W. Li, *Applied Nonlinear Control*, Prentice Hall 1991, §7.2, §9.2.

=======  ======  ==========================  ==============================================
gain     shape   unit                        default (how chosen)
=======  ======  ==========================  ==============================================
lam      (3,)    1/s                         (10, 10, 10): e decays as e^{−λt} on s = 0, so
                                             2 % is reached ln 50/λ = 0.39 s after sliding
k        (3,)    N·m, N, N                   (50, 50, 50): the paper's k
kd       (3,)    N·m·s/rad, N·s/m, N·s/m     (500, 1000, 700): s decays at K_D/M̂ per second
                                             (≈ 27 s⁻¹ for q2, 29 s⁻¹ for q3, ≥ 2.9 s⁻¹ for
                                             θ1 at q3 = π), chosen on the paper's literal
                                             set-point (benchmarks/tune_defaults.py): every
                                             joint within 2 % by 0.43 s, no overshoot. Larger
                                             K_D (8000) is unstable at dt = 1 ms
eps      (3,)    rad/s, m/s                  (0.01, 0.01, 0.01): the paper's ε
switch   —       —                           "ratio": the paper's eq. 7
=======  ======  ==========================  ==============================================

diag: s1, s2, s3.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from numba import njit

from cyltrack.control.abi import compile_law, triple
from cyltrack.control.base import Controller, Gains, Triple
from cyltrack.control.sliding import SWITCHES, shared_inputs, sliding_terms, switch
from cyltrack.model.dynamics import has_coulomb


@dataclass(frozen=True)
class SMCGains(Gains):
    lam: Triple = (10.0, 10.0, 10.0)
    k: Triple = (50.0, 50.0, 50.0)
    kd: Triple = (500.0, 1000.0, 700.0)
    eps: Triple = (0.01, 0.01, 0.01)
    switch: str = "ratio"
    _positive: ClassVar[tuple[str, ...]] = ("lam", "eps")
    _nonnegative: ClassVar[tuple[str, ...]] = ("k", "kd")
    _choices: ClassVar[dict[str, tuple[str, ...]]] = {"switch": SWITCHES}


#: the gains :func:`smc_lanes` reads; a law that runs it passes their offsets in its own gains,
#: ``G_SMC = TheirGains.offsets(*SMC_FIELDS)``
SMC_FIELDS = ("lam", "k", "kd", "eps", "switch")
G_SMC = SMCGains.offsets(*SMC_FIELDS)


@njit(cache=True, inline="always")
def _lanes(p, lam, k, kd, eps, sw, coulomb, q, qd, rd, rv, ra, tau_out, diag):
    for lane in range(q.shape[1]):
        s1, s2, s3, m1, m2, m3 = sliding_terms(p, lam, 0, q, qd, lane, rd, rv, ra, False,
                                               coulomb)
        tau_out[0, lane] = m1 + kd[0] * s1 + k[0] * switch(s1, sw, eps[0])
        tau_out[1, lane] = m2 + kd[1] * s2 + k[1] * switch(s2, sw, eps[1])
        tau_out[2, lane] = m3 + kd[2] * s3 + k[2] * switch(s3, sw, eps[2])
        diag[0, lane], diag[1, lane], diag[2, lane] = s1, s2, s3


@njit(cache=True, inline="always")
def smc_lanes(q, qd, q_d, qd_d, qdd_d, gains, at, model, tau_out, diag):
    """The SMC law on every lane: τ into tau_out, s into diag[0:3]. ``at`` holds the offsets of
    :data:`SMC_FIELDS` in ``gains`` (the caller's ``G_SMC``)."""
    p, rd, rv, ra = shared_inputs(model, q_d, qd_d, qdd_d)
    o_lam, o_k, o_kd, o_eps, o_switch = at
    # values in registers before the loop (see shared_inputs)
    lam, k, kd, eps = (triple(gains, o_lam), triple(gains, o_k), triple(gains, o_kd),
                       triple(gains, o_eps))
    sw = gains[o_switch]
    # the common case, ratio switch and no Coulomb friction, as a loop without calls (vectorised)
    if int(sw) == 1 and not has_coulomb(p):
        _lanes(p, lam, k, kd, eps, 1.0, False, q, qd, rd, rv, ra, tau_out, diag)
    else:
        _lanes(p, lam, k, kd, eps, sw, True, q, qd, rd, rv, ra, tau_out, diag)


@compile_law
def smc_law(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    smc_lanes(q, qd, q_d, qd_d, qdd_d, gains, G_SMC, model, tau_out, diag)


class SMC(Controller):
    """Corrected sliding-mode control (see the module docstring)."""

    name = "smc"
    gains_type = SMCGains
    law = staticmethod(smc_law)
    delta_form = "corrected"
    diag_names = ("s1", "s2", "s3")
