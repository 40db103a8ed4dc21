"""The true lumped uncertainty Δ: the torque the controller's nominal model misses.

For the sliding-mode family (e = q_d − q, s = ė + λe, q̇_r = q̇_d + λe, q̈_r = q̈_d + λė) the
closed loop is M ṡ + C s = −(τ − τ̂_m) + Δ with

    Δ = [M q̈_r + C(q, q̇) q̇_r + G + F]_plant − [M q̈_r + C(q, q̇) q̇_r + G + F]_model − d

(d the disturbance added to the plant's input), which is what τ_NN is meant to learn. For the
printed laws the same with q̇_d, q̈_d in place of q̇_r, q̈_r and no friction (their eq. 5). It is
evaluated on the recorded true state, after the run.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from cyltrack.control.sliding import sliding_terms
from cyltrack.validation import FloatArray


@njit(cache=True)
def lumped_uncertainty_k(p_plant, p_model, lam, printed, q, qd, Qd, Qdd, Qddd, D, out):
    """out (N, 3) ← Δ at every recorded sample, for the surface's λ = ``lam`` (3,)."""
    qT, qdT = q.T, qd.T  # (3, N): sample k is lane k of sliding_terms
    for k in range(q.shape[0]):
        _, _, _, a1, a2, a3 = sliding_terms(p_plant, lam, 0, qT, qdT, k, Qd[k], Qdd[k],
                                            Qddd[k], printed)
        _, _, _, b1, b2, b3 = sliding_terms(p_model, lam, 0, qT, qdT, k, Qd[k], Qdd[k],
                                            Qddd[k], printed)
        out[k, 0] = a1 - b1 - D[k, 0]
        out[k, 1] = a2 - b2 - D[k, 1]
        out[k, 2] = a3 - b3 - D[k, 2]


def lumped_uncertainty(p_plant: FloatArray, p_model: FloatArray, lam: FloatArray,
                       printed: bool, q: FloatArray, qd: FloatArray, Qd: FloatArray,
                       Qdd: FloatArray, Qddd: FloatArray, D: FloatArray) -> FloatArray:
    out = np.empty((q.shape[0], 3))
    c = np.ascontiguousarray
    lumped_uncertainty_k(c(p_plant), c(p_model), c(lam, dtype=np.float64), printed, c(q), c(qd),
                         c(Qd), c(Qdd), c(Qddd), c(D), out)
    return out
