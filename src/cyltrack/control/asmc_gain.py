"""SMC with an adaptive switching gain.

    s  = ė + λ e,  e = q_d − q
    τ  = M̂ q̈_r + Ĉ(q, q̇) q̇_r + Ĝ + F̂ + K_D s + K̂ · sw(s)
    K̂̇ = γ |s| − σ K̂,   K̂ ∈ [K_min, K_max]

The gain grows while the state is off the surface and leaks back when it is on it (the σ term),
so K̂ does not have to be set for the worst case in advance (F. Plestan et al., "New methodologies
for adaptive sliding mode control", Int. J. Control 83(9), 2010; Huang, Kuo & Chang, "Adaptive
sliding-mode control for nonlinear systems with uncertain parameters", IEEE T-SMC-B 38(2),
2008). Euler update at the control period, clipped to the bounds: K̂ stays in [K_min, K_max]
whatever |s| does, and with the leakage K̂ ≤ max(K̂(0), γ sup|s|/σ) as well (P. Ioannou &
J. Sun, *Robust Adaptive Control*, 1996, §8.5, σ-modification). The switching term is
discretised as in :mod:`.smc` (``discretisation``). Explicit, the sampled loop's number is
dt·(K_D + K̂ sw'(0))/M̂, so a grown K̂ makes the loop limit-cycle, and the adaptation integrates
the |s| the limit cycle keeps up: on paper/disturbance, explicit with ``ratio`` and the former
K_max = (500, 5000, 5000), K̂ reached (188, 2721, 2352) and τ's variation 1.3e6-1.8e6 N/s.
Implicit (the default), the step is stable for any K̂ (:mod:`.sampled`): on paper/disturbance
K̂ rises to K_max = (100, 1000, 300) and τ varies (10.5e3, 7.5e3, 6.0e3) per second; on
physical/sinusoid the median |Δτ| per sample is (0.049, 0.92, 0.52) against (154, 0.95, 0.42)
explicit with ``ratio``. With measurement noise (physical/noise) the noise drives K̂2 to ~720 N
and the deadbeat band dt K̂/M̂ widens with it: τ2 varies 510e3 N/s against 347e3 explicit
(``python benchmarks/tune_discrete.py compare``).

=======  ==============  ===========  ====================================================
gain     shape           unit         default (how chosen)
=======  ==============  ===========  ====================================================
lam      (3,)            1/s          (10, 10, 10): as SMC
kd       (3,)            as SMC       (500, 1000, 700): as SMC
eps      (3,)            as SMC       (0.01, 0.01, 0.01)
switch   —               —            "sign", discretisation "implicit", hold "midpoint":
                                      as SMC (the hold's memory after K̂ in the state)
gamma    (3,)            torque/m     (2000, 20000, 20000): K̂ reaches ~100-1000 within
                                      a second on the mismatch case
sigma    —               1/s          0.5
k0       (3,)            N·m, N       (50, 50, 50): start at the SMC gain
k_min    (3,)            N·m, N       (0, 0, 0)
k_max    (3,)            N·m, N       (100, 1000, 300): the arm's actuator limits
                                      (ArmParameters.tau_max), since a switching gain the
                                      actuator cannot deliver is never applied; taken
                                      from the plant, not tuned
=======  ==============  ===========  ====================================================

diag: s1-s3, K1-K3.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from cyltrack.control.abi import compile_law
from cyltrack.control.base import Gains, SwitchingController, Triple
from cyltrack.control.sliding import (
    DISCRETISATIONS,
    HOLDS,
    SWITCHES,
    hold_lane,
    hold_memory,
    implicit_feedback,
    sliding_terms,
    switch,
)
from cyltrack.model.dynamics import mass_diag_s
from cyltrack.model.params import ArmParameters
from cyltrack.validation import FloatArray


@dataclass(frozen=True)
class AdaptiveGainSMCGains(Gains):
    lam: Triple = (10.0, 10.0, 10.0)
    kd: Triple = (500.0, 1000.0, 700.0)
    eps: Triple = (0.01, 0.01, 0.01)
    switch: str = "sign"
    discretisation: str = "implicit"
    hold: str = "midpoint"
    gamma: Triple = (2000.0, 20000.0, 20000.0)
    sigma: float = 0.5
    k0: Triple = (50.0, 50.0, 50.0)
    k_min: Triple = (0.0, 0.0, 0.0)
    k_max: Triple = (100.0, 1000.0, 300.0)
    _positive: ClassVar[tuple[str, ...]] = ("lam", "eps")
    _nonnegative: ClassVar[tuple[str, ...]] = ("kd", "gamma", "sigma", "k0", "k_min", "k_max")
    _choices: ClassVar[dict[str, tuple[str, ...]]] = {"switch": SWITCHES,
                                                      "discretisation": DISCRETISATIONS,
                                                      "hold": HOLDS}

    def __post_init__(self) -> None:
        super().__post_init__()
        for j in range(3):
            if not self.k_min[j] <= self.k0[j] <= self.k_max[j]:
                raise ValueError(f"AdaptiveGainSMCGains.k0: joint {j + 1} must lie in "
                                 f"[k_min, k_max] = [{self.k_min[j]}, {self.k_max[j]}], got "
                                 f"{self.k0[j]}")


(G_LAM, G_KD, G_EPS, G_SWITCH, G_DISCRETISATION, G_HOLD, G_GAMMA, G_SIGMA, G_K_MIN,
 G_K_MAX) = AdaptiveGainSMCGains.offsets("lam", "kd", "eps", "switch", "discretisation", "hold",
                                         "gamma", "sigma", "k_min", "k_max")
#: where the state's blocks sit: the adapted gains K̂, then the hold's memory
#: (sliding.hold_memory)
S_K, S_HOLD = 0, 3


@compile_law
def asmc_gain_law(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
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
            K = state[lane, S_K + j]
            if implicit:
                Mj = M1 if j == 0 else (M2 if j == 1 else M3)
                tau_out[j, lane] = mj + implicit_feedback(sj, gains[G_SWITCH], gains[G_EPS + j],
                                                          K, gains[G_KD + j], dt / Mj)
            else:
                tau_out[j, lane] = (mj + gains[G_KD + j] * sj
                                    + K * switch(sj, gains[G_SWITCH], gains[G_EPS + j]))
            diag[j, lane] = sj
            diag[3 + j, lane] = K
            k = K + dt * (gains[G_GAMMA + j] * abs(sj) - gains[G_SIGMA] * K)
            lo = gains[G_K_MIN + j]
            hi = gains[G_K_MAX + j]
            state[lane, S_K + j] = lo if k < lo else (hi if k > hi else k)


class AdaptiveGainSMC(SwitchingController):
    """SMC with an adaptive switching gain (see the module docstring)."""

    switch_gain = "k_max"  # the number at the largest gain the adaptation can reach

    name = "asmc-gain"
    gains_type = AdaptiveGainSMCGains
    law = staticmethod(asmc_gain_law)
    delta_form = "corrected"
    diag_names = ("s1", "s2", "s3", "K1", "K2", "K3")

    def initial_state(self, model: ArmParameters, dt: float) -> FloatArray:
        g: AdaptiveGainSMCGains = self.gains  # type: ignore[assignment]
        return np.concatenate([np.asarray(g.k0, dtype=np.float64), hold_memory(g.hold)])
