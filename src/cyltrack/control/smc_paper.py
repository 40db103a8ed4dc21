"""SMC exactly as printed (eqs. 3-7), kept for the audit.

    s = ė + λ e,  e = q_d − q                          (eq. 3)
    τ = M̂ q̈_d + Ĉ(q, q̇) q̇_d + Ĝ  −  k · sw(s)          (eqs. 4-7)

With this sign the error dynamics are M ë + C ė = +k sw(s) (+ Δ): positive feedback on s, so the
law diverges (docs: *Audit*, §2: linearised inside the boundary layer the roots are +220 and
−9.6 s⁻¹ for k = 50, ε = 0.01, λ = 10). The printed C(q) multiplies velocity products and is
ill-typed against q̇_d; the consistent Christoffel Ĉ(q, q̇) is used in its place.

=======  =====  ========  ===========================================
gain     shape  unit      default
=======  =====  ========  ===========================================
lam      (3,)   1/s       (10, 10, 10) as the docs' *Audit*, §2
k        (3,)   N·m, N    (50, 50, 50)
eps      (3,)   rad/s…    (0.01, 0.01, 0.01)
switch   —      —         "ratio" (eq. 7)
=======  =====  ========  ===========================================

diag: s1, s2, s3.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from numba import njit

from cyltrack.control.abi import compile_law
from cyltrack.control.base import Gains, SwitchingController, Triple
from cyltrack.control.sliding import SWITCHES, sliding_terms, switch


@dataclass(frozen=True)
class SMCPaperGains(Gains):
    lam: Triple = (10.0, 10.0, 10.0)
    k: Triple = (50.0, 50.0, 50.0)
    eps: Triple = (0.01, 0.01, 0.01)
    switch: str = "ratio"
    _positive: ClassVar[tuple[str, ...]] = ("lam", "eps")
    _nonnegative: ClassVar[tuple[str, ...]] = ("k",)
    _choices: ClassVar[dict[str, tuple[str, ...]]] = {"switch": SWITCHES}


#: the gains :func:`smc_paper_lanes` reads; a law that runs it passes their offsets in its own
#: gains, ``G_SMC_PAPER = TheirGains.offsets(*SMC_PAPER_FIELDS)``
SMC_PAPER_FIELDS = ("lam", "k", "eps", "switch")
G_SMC_PAPER = SMCPaperGains.offsets(*SMC_PAPER_FIELDS)


@njit(cache=True, inline="always")
def smc_paper_lanes(q, qd, q_d, qd_d, qdd_d, gains, at, model, tau_out, diag):
    """The printed SMC on every lane: τ into tau_out, s into diag[0:3]. ``at`` holds the offsets
    of :data:`SMC_PAPER_FIELDS` in ``gains`` (the caller's ``G_SMC_PAPER``)."""
    o_lam, o_k, o_eps, o_switch = at
    for lane in range(q.shape[1]):
        s1, s2, s3, m1, m2, m3 = sliding_terms(model, gains, o_lam, q, qd, lane, q_d, qd_d,
                                               qdd_d, True)
        tau_out[0, lane] = m1 - gains[o_k] * switch(s1, gains[o_switch], gains[o_eps])
        tau_out[1, lane] = m2 - gains[o_k + 1] * switch(s2, gains[o_switch], gains[o_eps + 1])
        tau_out[2, lane] = m3 - gains[o_k + 2] * switch(s3, gains[o_switch], gains[o_eps + 2])
        diag[0, lane], diag[1, lane], diag[2, lane] = s1, s2, s3


@compile_law
def smc_paper_law(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    smc_paper_lanes(q, qd, q_d, qd_d, qdd_d, gains, G_SMC_PAPER, model, tau_out, diag)


class SMCPaper(SwitchingController):
    """The printed SMC (see the module docstring): diverges by construction."""

    name = "smc-paper"
    gains_type = SMCPaperGains
    law = staticmethod(smc_paper_law)
    delta_form = "printed"
    diag_names = ("s1", "s2", "s3")
