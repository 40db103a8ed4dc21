"""SMC exactly as printed (eqs. 3-7), kept for the audit.

    s = ė + λ e,  e = q_d − q                          (eq. 3)
    τ = M̂ q̈_d + Ĉ(q, q̇) q̇_d + Ĝ  −  k · sw(s)          (eqs. 4-7)

With this sign the error dynamics are M ë + C ė = +k sw(s) (+ Δ): positive feedback on s, so the
law diverges (PAPER_NOTES §3: linearised inside the boundary layer the roots are +220 and
−9.6 s⁻¹ for k = 50, ε = 0.01, λ = 10). The printed C(q) multiplies velocity products and is
ill-typed against q̇_d; the consistent Christoffel Ĉ(q, q̇) is used in its place.

=======  =====  ========  ===========================================
gain     shape  unit      default
=======  =====  ========  ===========================================
lam      (3,)   1/s       (10, 10, 10) as PAPER_NOTES §3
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
from cyltrack.control.base import Controller, Gains, Triple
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


@njit(cache=True, inline="always")
def smc_paper_lanes(q, qd, q_d, qd_d, qdd_d, gains, model, tau_out, diag):
    """The printed SMC on every lane: τ into tau_out, s into diag[0:3]. ``gains`` starts with
    its layout (lam, k, eps, switch), as
    :class:`~cyltrack.control.asmc_nn_paper.ASMCNNPaperGains` does."""
    for lane in range(q.shape[1]):
        s1, s2, s3, m1, m2, m3 = sliding_terms(model, gains, 0, q, qd, lane, q_d, qd_d,
                                               qdd_d, True)
        tau_out[0, lane] = m1 - gains[3] * switch(s1, gains[9], gains[6])
        tau_out[1, lane] = m2 - gains[4] * switch(s2, gains[9], gains[7])
        tau_out[2, lane] = m3 - gains[5] * switch(s3, gains[9], gains[8])
        diag[0, lane], diag[1, lane], diag[2, lane] = s1, s2, s3


@compile_law
def smc_paper_law(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    smc_paper_lanes(q, qd, q_d, qd_d, qdd_d, gains, model, tau_out, diag)


class SMCPaper(Controller):
    """The printed SMC (see the module docstring): diverges by construction."""

    name = "smc-paper"
    gains_type = SMCPaperGains
    law = staticmethod(smc_paper_law)
    delta_form = "printed"
    diag_names = ("s1", "s2", "s3")
