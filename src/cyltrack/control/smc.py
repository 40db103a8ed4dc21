"""Sliding-mode control, corrected (the paper's eqs. 3-7 in the Slotine-Li form).

    s = ė + λ e,   e = q_d − q                                           (eq. 3)
    τ = M̂ q̈_r + Ĉ(q, q̇) q̇_r + Ĝ + F̂  +  K_D s  +  K · sw(s)            (eqs. 4-7, corrected)
    q̇_r = q̇_d + λ e,  q̈_r = q̈_d + λ ė

so that, on an exact model, M ṡ + C s = −K_D s − K sw(s) and V = ½ sᵀ M s has
V̇ = −sᵀ K_D s − Σ K_i s_i sw(s_i) ≤ 0 (Ṁ − 2C skew). sw is selectable: ``sign``; ``ratio``
s/(ε+|s|) (the paper's eq. 7); ``sat`` sat(s/ε); ``tanh`` tanh(s/ε). The printed eqs. 5-6 have
the opposite sign on the switching term and no λ terms (:mod:`.smc_paper`).
Reference: J.-J. E. Slotine & W. Li, *Applied Nonlinear Control*, Prentice Hall 1991, §7.2, §9.2.

In discrete time (``discretisation``, :mod:`.sliding`): ``explicit`` holds K_D s_k + K sw(s_k)
over the period, which is stable only while dt·(K_D + K sw'(0))/M̂_jj < 2
(:mod:`.sampled`): 5.2 on θ1 at q3 = 0.45 m with K_D = 500, K/ε = 5000 and dt = 1 ms, so θ1
limit-cycles (τ1 changing by a median 55 N·m every sample on ``physical/sinusoid``).
``implicit`` (the default) takes K_D s + K σ at s_{k+1} of the implicit Euler step of
M̂_jj ṡ = −K_D s − K σ, σ ∈ sw(s_{k+1}) (V. Acary & B. Brogliato, Systems & Control Letters 59,
2010; V. Acary, B. Brogliato & Y. Orlov, IEEE TAC 57(5), 2012): with ``sign``,
σ = proj_[−1,1](M̂ s_k/(dt K)), deadbeat inside the band |s_k| ≤ dt K/M̂, stable at any period.

==============  ======  =======================  =============================================
gain            shape   unit                     default (how chosen)
==============  ======  =======================  =============================================
lam             (3,)    1/s                      (10, 10, 10): e decays as e^{−λt} on s = 0,
                                                 so 2 % is reached ln 50/λ = 0.39 s after
                                                 sliding
k               (3,)    N·m, N, N                (50, 50, 50): the paper's k
kd              (3,)    N·m·s/rad, N·s/m, N·s/m  (500, 1000, 700): s decays at K_D/M̂ per
                                                 second (≈ 27 s⁻¹ for q2, 29 s⁻¹ for q3,
                                                 ≥ 2.9 s⁻¹ for θ1 at q3 = π), chosen on the
                                                 paper's literal set-point
                                                 (benchmarks/tune_defaults.py): every joint
                                                 within 2 % by 0.43 s, no overshoot. Larger
                                                 K_D (8000) is unstable at dt = 1 ms
                                                 (explicit)
eps             (3,)    rad/s, m/s               (0.01, 0.01, 0.01): the paper's ε (unused by
                                                 ``sign``)
switch          —       —                        "sign": with the implicit step, the
                                                 set-valued Sgn of Acary & Brogliato.
                                                 ``ratio`` (the paper's eq. 7) is
                                                 chattering-free too when implicit, and
                                                 tracks worse (below)
discretisation  —       —                        "implicit", against "explicit", by the rule
                                                 of ``python benchmarks/tune_discrete.py
                                                 compare`` (the lower median |Δτ| on
                                                 physical/sinusoid, then its RMSE). There,
                                                 with the midpoint hold, median |Δτ| per
                                                 sample (0.049, 0.95, 0.55) against (56,
                                                 0.96, 0.51) explicit; RMSE over t ≥ 1 s
                                                 (1.1e-6, 3.9e-7, 5.0e-7) against (1.1e-6,
                                                 4.0e-7, 5.0e-7) at the samples and (2.6e-6,
                                                 3.9e-7, 5.0e-7) between them (the explicit
                                                 θ1 limit cycle hides its error between
                                                 samples); implicit ``ratio`` (1.1e-6,
                                                 4.0e-7, 5.1e-7). With measurement noise
                                                 (physical/noise) the deadbeat gain raises
                                                 τ's variation on q2, q3 (70e3, 65e3 N/s
                                                 against 45e3, 39e3 explicit; implicit
                                                 ``ratio`` 43e3, 37e3)
hold            —       —                        "midpoint" (the model torque extrapolated
                                                 to the middle of the period, :mod:`.sliding`)
                                                 against "sample", by the same rule: medians
                                                 within 1 %, RMSE over t ≥ 1 s (1.1e-6,
                                                 3.9e-7, 5.0e-7) against (3.1e-6, 8.9e-7,
                                                 9.8e-7). On physical/noise τ's variation is
                                                 1-6 % higher (32e3, 70e3, 65e3 against 32e3,
                                                 66e3, 63e3 N/s), on physical/mismatch the
                                                 RMSE within 1 %. Its memory is the state
                                                 (:func:`~.sliding.hold_memory`)
==============  ======  =======================  =============================================

diag: s1, s2, s3.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from numba import njit

from cyltrack.control.abi import compile_law, triple
from cyltrack.control.base import Gains, SwitchingController, Triple
from cyltrack.control.sliding import (
    DISCRETISATIONS,
    HOLD_WIDTH,
    HOLDS,
    SWITCHES,
    hold_lane,
    hold_memory,
    implicit_feedback,
    implicit_sign_feedback,
    shared_inputs,
    sliding_terms,
    switch,
)
from cyltrack.model.dynamics import has_coulomb, mass_diag_s
from cyltrack.model.params import ArmParameters
from cyltrack.validation import FloatArray


@dataclass(frozen=True)
class SMCGains(Gains):
    lam: Triple = (10.0, 10.0, 10.0)
    k: Triple = (50.0, 50.0, 50.0)
    kd: Triple = (500.0, 1000.0, 700.0)
    eps: Triple = (0.01, 0.01, 0.01)
    switch: str = "sign"
    discretisation: str = "implicit"
    hold: str = "midpoint"
    _positive: ClassVar[tuple[str, ...]] = ("lam", "eps")
    _nonnegative: ClassVar[tuple[str, ...]] = ("k", "kd")
    _choices: ClassVar[dict[str, tuple[str, ...]]] = {"switch": SWITCHES,
                                                      "discretisation": DISCRETISATIONS,
                                                      "hold": HOLDS}


#: the gains :func:`smc_lanes` reads; a law that runs it passes their offsets in its own gains,
#: ``G_SMC = TheirGains.offsets(*SMC_FIELDS)``
SMC_FIELDS = ("lam", "k", "kd", "eps", "switch", "discretisation", "hold")
G_SMC = SMCGains.offsets(*SMC_FIELDS)


# The general loops are called, not inlined: numba types and lowers an inlined function again
# at each call site, and four inlined loops (each with the sliding terms, M̂, Ĉ, F̂) were most
# of smc_law's and asmc_nn_law's compile time. Only the default path's two loops, which
# vectorise, are inlined. error_model="numpy" as the law's own (compile_law): x/0 is inf, not an
# exception.
@njit(cache=True, error_model="numpy")
def _lanes(p, lam, k, kd, eps, sw, coulomb, hold, state, o_mem, q, qd, rd, rv, ra, tau_out,
           diag):
    for lane in range(q.shape[1]):
        s1, s2, s3, m1, m2, m3 = sliding_terms(p, lam, 0, q, qd, lane, rd, rv, ra, False,
                                               coulomb)
        if hold:
            m1, m2, m3 = hold_lane(state, o_mem, lane, m1, m2, m3)
        tau_out[0, lane] = m1 + kd[0] * s1 + k[0] * switch(s1, sw, eps[0])
        tau_out[1, lane] = m2 + kd[1] * s2 + k[1] * switch(s2, sw, eps[1])
        tau_out[2, lane] = m3 + kd[2] * s3 + k[2] * switch(s3, sw, eps[2])
        diag[0, lane], diag[1, lane], diag[2, lane] = s1, s2, s3


@njit(cache=True, error_model="numpy")
def _lanes_implicit(p, lam, k, kd, eps, sw, h, coulomb, hold, state, o_mem, q, qd, rd, rv, ra,
                    tau_out, diag):
    for lane in range(q.shape[1]):
        s1, s2, s3, m1, m2, m3 = sliding_terms(p, lam, 0, q, qd, lane, rd, rv, ra, False,
                                               coulomb)
        if hold:
            m1, m2, m3 = hold_lane(state, o_mem, lane, m1, m2, m3)
        M1, M2, M3 = mass_diag_s(p, q[2, lane])
        tau_out[0, lane] = m1 + implicit_feedback(s1, sw, eps[0], k[0], kd[0], h / M1)
        tau_out[1, lane] = m2 + implicit_feedback(s2, sw, eps[1], k[1], kd[1], h / M2)
        tau_out[2, lane] = m3 + implicit_feedback(s3, sw, eps[2], k[2], kd[2], h / M3)
        diag[0, lane], diag[1, lane], diag[2, lane] = s1, s2, s3


@njit(cache=True, inline="always")
def _model_lanes(p, lam, q, qd, rd, rv, ra, tau_out, diag):
    # the default path (implicit sign, no Coulomb friction in the model) in passes whose loops
    # have no calls or branches, which LLVM vectorises across lanes. The first: τ_m into
    # tau_out, s into diag
    for lane in range(q.shape[1]):
        s1, s2, s3, m1, m2, m3 = sliding_terms(p, lam, 0, q, qd, lane, rd, rv, ra, False,
                                               False)
        tau_out[0, lane], tau_out[1, lane], tau_out[2, lane] = m1, m2, m3
        diag[0, lane], diag[1, lane], diag[2, lane] = s1, s2, s3


@njit(cache=True)
def _hold_lanes(state, o_mem, tau_out):
    # with the midpoint hold, the second: the held τ_m, lane by lane (the state's rows are
    # lanes, so the loads and stores are strided; kept out of the vectorised passes, which they
    # would stop vectorising)
    for lane in range(tau_out.shape[1]):
        tau_out[0, lane], tau_out[1, lane], tau_out[2, lane] = hold_lane(
            state, o_mem, lane, tau_out[0, lane], tau_out[1, lane], tau_out[2, lane])


@njit(cache=True, inline="always")
def _feedback_lanes_implicit_sign(p, k, kd, h, q, tau_out, diag):
    # the last: the implicit sign feedback added; τ_m (held) + u, as _lanes_implicit adds them,
    # so the same bits (a double stored and loaded back is unchanged)
    for lane in range(q.shape[1]):
        M1, M2, M3 = mass_diag_s(p, q[2, lane])
        tau_out[0, lane] = tau_out[0, lane] + implicit_sign_feedback(diag[0, lane], k[0], kd[0],
                                                                     h / M1)
        tau_out[1, lane] = tau_out[1, lane] + implicit_sign_feedback(diag[1, lane], k[1], kd[1],
                                                                     h / M2)
        tau_out[2, lane] = tau_out[2, lane] + implicit_sign_feedback(diag[2, lane], k[2], kd[2],
                                                                     h / M3)


@njit(cache=True, inline="always")
def smc_lanes(q, qd, q_d, qd_d, qdd_d, gains, at, model, dt, state, tau_out, diag):
    """The SMC law on every lane: τ into tau_out, s into diag[0:3]. ``at`` holds the offsets of
    :data:`SMC_FIELDS` in ``gains`` (the caller's ``G_SMC``); ``dt`` is the control period (the
    implicit discretisation's h). With the ``midpoint`` hold the state's last
    :data:`~.sliding.HOLD_WIDTH` columns are its memory (:func:`~.sliding.hold_memory`, the last
    sample's τ_m in the first three; :func:`~.sliding.hold_lane`)."""
    p, rd, rv, ra = shared_inputs(model, q_d, qd_d, qdd_d)
    # an offset computed at run time (not a literal), so that every law calling the loops below
    # shares one compiled signature
    o_mem = state.shape[1] - HOLD_WIDTH
    o_lam, o_k, o_kd, o_eps, o_switch, o_disc, o_hold = at
    # values in registers before the loop (see shared_inputs)
    lam, k, kd, eps = (triple(gains, o_lam), triple(gains, o_k), triple(gains, o_kd),
                       triple(gains, o_eps))
    sw = gains[o_switch]
    hold = int(gains[o_hold]) == 1
    coulomb = has_coulomb(p)
    if int(gains[o_disc]) == 1:
        if int(sw) == 0 and not coulomb:
            _model_lanes(p, lam, q, qd, rd, rv, ra, tau_out, diag)
            if hold:
                _hold_lanes(state, o_mem, tau_out)
            _feedback_lanes_implicit_sign(p, k, kd, dt, q, tau_out, diag)
        else:
            _lanes_implicit(p, lam, k, kd, eps, sw, dt, coulomb, hold, state, o_mem, q, qd, rd,
                            rv, ra, tau_out, diag)
    else:
        _lanes(p, lam, k, kd, eps, sw, coulomb, hold, state, o_mem, q, qd, rd, rv, ra, tau_out,
               diag)


@compile_law
def smc_law(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    smc_lanes(q, qd, q_d, qd_d, qdd_d, gains, G_SMC, model, dt, state, tau_out, diag)


class SMC(SwitchingController):
    """Corrected sliding-mode control (see the module docstring)."""

    name = "smc"
    gains_type = SMCGains
    law = staticmethod(smc_law)
    delta_form = "corrected"
    diag_names = ("s1", "s2", "s3")

    def initial_state(self, model: ArmParameters, dt: float) -> FloatArray:
        """The ``midpoint`` hold's memory, the last sample's τ_m: NaN (none yet); empty for
        ``sample``."""
        return hold_memory(self.gains.hold)  # type: ignore[attr-defined]
