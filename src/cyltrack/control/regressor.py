"""A neural law's regressor over a run, and how far from degenerate it is.

    Φ ∈ R^{N × k},   Φ[t, i] = φ_i(x_t) = exp(−‖x_t − c_i‖² / (2 b²))

over the run's N samples x_t = ((q_t − q_c)/q_s, q̇_t/q̇_s, s_t/s_s) (the recorded, true q and
q̇; s as the law reported it) and the k centres placed (padding, and centres a degenerate orbit
left unplaced, are not features). τ_NN = Φ W can only be what W's k columns span on the run, so
what matters is how many independent directions Φ has, measured by its singular values
σ_1 ≥ … ≥ σ_k (numpy's SVD of a triangular factor, :func:`spectra`):

- ``rank``: the number of σ_i > :data:`RANK_RTOL` · σ_1 (a threshold rank);
- ``entropy_rank``: exp(−Σ p_i ln p_i), p_i = σ_i / Σσ, the effective rank of O. Roy &
  M. Vetterli, "The effective rank: a measure of effective dimensionality", EUSIPCO 2007: k for
  k equal singular values, near 1 when one dominates;
- ``condition``: σ_1 / σ_k (inf when σ_k = 0), and ``condition_with_bias`` the same for
  [Φ, φ_0] when the network has a bias unit (its feature the k + 1-th column). Gaussians that
  cover an orbit evenly sum to nearly a constant, so [Φ, φ_0] is worse conditioned than Φ: the
  bias unit and the features' mean are nearly one direction.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np

from cyltrack.control.base import Controller
from cyltrack.control.rbf import N_IN, rbf_centres
from cyltrack.sim.result import Result
from cyltrack.validation import FloatArray

#: ln of the smallest normal float: exp of less is flushed to 0 in :func:`features`
_LN_TINY = math.log(sys.float_info.min)

#: the largest σ_1/σ_m of a regressor whose spectra :func:`spectra` takes from its Gram matrix
GRAM_CONDITION = 100.0

#: singular values above this fraction of the largest count towards ``rank``
RANK_RTOL = 1.0e-6


@dataclass(frozen=True)
class RegressorStats:
    """The singular values of a run's regressor Φ and what they say (module docstring)."""

    n_samples: int
    n_features: int
    singular_values: FloatArray
    rank: int
    entropy_rank: float
    condition: float
    condition_with_bias: float | None

    def summary(self) -> str:
        """One line: ``rank r/k (entropy e), condition c[, with bias cb]``."""
        out = (f"rank {self.rank}/{self.n_features} (entropy {self.entropy_rank:.1f}), "
               f"condition {self.condition:.3g}")
        if self.condition_with_bias is not None:
            out += f", with the bias unit {self.condition_with_bias:.3g}"
        return out


def features(x: FloatArray, centres: FloatArray, width: float) -> FloatArray:
    """Φ (N × k): exp(−‖x_t − c_i‖² / (2 b²)) for inputs ``x`` (N × 9) and ``centres`` (k × 9),
    by the direct formula (not the law's expanded, vectorised one), with the values below the
    smallest normal float (about 2.2e-308) as 0."""
    from scipy.spatial.distance import cdist  # scipy is slow to import; only this needs it

    d2 = cdist(np.asarray(x, dtype=np.float64), np.asarray(centres, dtype=np.float64),
               "sqeuclidean")
    arg = -d2 / (2.0 * width * width)
    # Below ln(smallest normal) exp underflows to a subnormal or 0, and libm's slow path for it
    # took 3/4 of the time on a narrow orbit network (86 % of the entries): those are 0 here.
    phi = np.zeros_like(arg)
    np.exp(arg, out=phi, where=arg >= _LN_TINY)
    return phi


def has_network(controller: Controller) -> bool:
    """Whether ``controller`` is a neural law of :mod:`.rbf` (its gains name the network's)."""
    names = controller.gains.as_dict()
    return all(k in names for k in ("n_centres", "width", "q_c", "q_s", "qd_s", "s_s", "seed"))


def run_network(result: Result, controller: Controller) -> Controller:
    """``controller`` as it ran in ``result`` (``controller.for_run`` on the result's reference),
    checked against the gains the result's config recorded."""
    if not has_network(controller):
        raise ValueError(f"controller: {controller.name} has no RBF network")
    run = controller.for_run(result.t, result.q_d, result.qd_d, None)
    cfg = result.config.get("controller") if result.config else None
    if cfg is not None:
        recorded = cfg.get("name"), cfg.get("gains")
        if recorded[0] != run.name or recorded[1] is None or \
                run.gains_type.from_dict(dict(recorded[1])) != run.gains:
            why = (f"; it diverged at t = {result.divergence.time:.6g} s, so its reference is cut "
                   f"short" if result.divergence is not None else "")
            raise ValueError(f"result: its controller ({recorded[0]}) is not this {run.name} on "
                             f"its reference{why}")
    return run


def regressor(result: Result, controller: Controller, *,
              window: tuple[float, float] | None = None) -> tuple[FloatArray, FloatArray | None]:
    """(Φ, φ_0): the run's regressor over the samples with t in ``window`` (all by default), and
    its bias unit's feature over them (None without one; see :mod:`.rbf`)."""
    run = run_network(result, controller)
    g: Any = run.gains
    c = getattr(run, "centres", None)
    centres = rbf_centres(g.n_centres, g.seed) if c is None else np.asarray(c)
    t = result.t
    rows = np.ones(t.shape[0], dtype=bool) if window is None else (
        (t >= window[0] - 1e-12) & (t <= window[1] + 1e-12))
    if not rows.any():
        raise ValueError(f"window: no sample of the run (t in [{t[0]}, {t[-1]}] s) lies in "
                         f"{window}")
    try:
        s = np.stack([result.diag[f"s{j}"] for j in (1, 2, 3)], axis=1)
    except KeyError:
        raise ValueError("result: it does not record s1-s3 (not a neural law's run)") from None
    x = np.hstack([(result.q - np.asarray(g.q_c)) / np.asarray(g.q_s),
                   result.qd / np.asarray(g.qd_s), s / np.asarray(g.s_s)])[rows]
    assert x.shape[1] == N_IN
    b = float(g.width)
    kind = getattr(g, "bias", "none")
    phi0 = (None if kind == "none" else np.ones(x.shape[0]) if kind == "constant"
            else np.exp(-np.sum(x[:, 6:] ** 2, axis=1) / (2.0 * b * b)))
    return features(x, centres, b), phi0


def spectra(a: FloatArray, k: int) -> tuple[FloatArray, FloatArray]:
    """The singular values of ``a[:, :k]`` and of ``a`` (N × m, k ≤ m), from one triangular
    factor R of a = QR (Q's columns orthonormal): a[:, :k] = Q R[:, :k], so its singular
    values are those of R[:k, :k], and a's are R's.

    R comes from the Cholesky factor of aᵀa when that is accurate, else from Householder QR
    (numpy's, LAPACK's geqrf). Through the Gram matrix a singular value σ_i moves by about
    eps·(σ_1/σ_i)²·σ_i, so the fast factor is kept only while σ_1/σ_m ≤ :data:`GRAM_CONDITION`
    (errors ≤ 1e4·eps relative; σ_1/σ_m bounds a[:, :k]'s ratio too, the spectra interlacing).
    On a 20001 × 52 regressor it is 2 ms against 20 ms for QR, on one thread."""
    if a.shape[0] <= a.shape[1]:  # no taller than wide: no factor to gain by
        return _svd(a[:, :k]), _svd(a)
    try:
        r: FloatArray = np.asarray(np.linalg.cholesky(a.T @ a).T, dtype=np.float64)
        sv = _svd(r)
        accurate = bool(sv[-1] > 0.0 and sv[0] <= GRAM_CONDITION * sv[-1])
    except np.linalg.LinAlgError:  # aᵀa not positive definite in floating point
        accurate = False
    if not accurate:
        r = np.asarray(np.linalg.qr(a, mode="r"), dtype=np.float64)
        sv = _svd(r)
    return _svd(r[:k, :k]), sv


def _svd(a: FloatArray) -> FloatArray:
    return np.asarray(np.linalg.svd(a, compute_uv=False), dtype=np.float64)


def _condition(sv: FloatArray) -> float:
    return float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")


def regressor_stats(result: Result, controller: Controller, *,
                    window: tuple[float, float] | None = None) -> RegressorStats:
    """The singular values, ranks and condition numbers of ``result``'s regressor (module
    docstring); ``controller`` is the one the run was given (before ``for_run``)."""
    phi, phi0 = regressor(result, controller, window=window)
    a = phi if phi0 is None else np.hstack([phi, phi0[:, None]])
    sv, sv1 = spectra(a, phi.shape[1])
    total = float(sv.sum())
    p = sv[sv > 0] / total if total > 0 else np.zeros(0)
    erank = float(np.exp(-np.sum(p * np.log(p)))) if p.size else 0.0
    with_bias = None
    if phi0 is not None:
        with_bias = _condition(sv1)
    return RegressorStats(n_samples=int(phi.shape[0]), n_features=int(phi.shape[1]),
                          singular_values=sv, rank=int(np.sum(sv > RANK_RTOL * sv[0])),
                          entropy_rank=erank, condition=_condition(sv),
                          condition_with_bias=with_bias)
