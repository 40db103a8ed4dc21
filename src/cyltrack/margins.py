"""Does a run meet its law's stated guarantee? Robustness margins from the true uncertainty Δ.

A sliding-mode law's convergence proof assumes its robust gain dominates what the nominal model
misses. With e = q_d − q, s = ė + λe and τ = τ̂_m + K_D s + (robust term), the closed loop per
joint is (:mod:`cyltrack.control.sliding`)

    M ṡ + C s = −K_D s − (robust term) + Δ,

Δ the lumped uncertainty a run records (:attr:`cyltrack.sim.result.Result.delta`: model error,
friction, disturbance). The reaching condition s_j ṡ_j ≤ −η|s_j| holds outside the boundary
layer when the robust gain exceeds |Δ_j| (J.-J. E. Slotine & W. Li, *Applied Nonlinear
Control*, 1991, §7.1-7.2, eq. 7.6). Per law, the condition checked over the window:

=============  =========================================  ==========================================
law            condition per joint j                      ``available`` / ``required``
=============  =========================================  ==========================================
smc            K_j > max |Δ_j|                            K_j / max |Δ_j|
asmc-nn        K_j > max |Δ_j − τ_NN,j|                   K_j / max of the network's residual
asmc-gain      K̂_j(t) > |Δ_j(t)| at every sample          min K̂_j / max |Δ_j| (holds is pointwise)
fsmc           K_j ū > max |Δ_j|                          K_j ū / max |Δ_j|, ū = the fuzzy output's
                                                          largest magnitude
stsmc          Levant's conditions on ρ = Δ/M̂_jj (below)  α / C and λ / √(4C(α + C)/(α − C))
smc-paper,     the printed switching term has the sign    −K_j / max |Δ_j|: it cannot hold
asmc-nn-paper  that makes s grow
=============  =========================================  ==========================================

Super-twisting: per joint, with M̂ ṡ = −k1 |s|^½ sgn(s) − v + Δ and v̇ = k2 sgn(s) (the K_D s
term only helps, and is left out of the condition), divided by M̂_jj: λ = k1/M̂, α = k2/M̂ and the
perturbation ρ = Δ_j/M̂_jj with |ρ̇| ≤ C. The classical sufficient condition for finite-time
convergence to s = ṡ = 0 is

    α > C,   λ² ≥ 4 C (α + C) / (α − C)

(A. Levant, "Sliding order and sliding accuracy in sliding mode control", Int. J. Control
58(6), 1993; restated in Y. Shtessel, C. Edwards, L. Fridman & A. Levant, *Sliding Mode Control
and Observation*, Birkhäuser 2014, §4.3). C is measured as the largest |Δρ/Δt| between
consecutive samples of the window, which includes the zero-order hold's steps (an upper
estimate); M̂_jj is taken at its largest over the window's states, where λ and α are smallest.

PID, CTC and PD-gravity state no such condition: they get no margin.

The margins are a pure function of a :class:`~cyltrack.sim.result.Result` (its config names
the controller and its gains).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from cyltrack.metrics import window_mask
from cyltrack.validation import FloatArray

#: fsmc: the fuzzy switching output's largest magnitude (:mod:`cyltrack.control.fsmc`: the
#: centroid of the outermost clipped set, 8/9)
FSMC_U_MAX = 8.0 / 9.0


@dataclass(frozen=True)
class Margin:
    """One condition of one law on one joint, checked on one run."""

    controller: str
    joint: int  # 1, 2, 3
    condition: str
    available: float  # what the law brings (a gain, in torque units)
    required: float  # what the run needed (a bound measured on it)
    holds: bool

    @property
    def ratio(self) -> float:
        """available / required (> 1 where a single bound is the whole condition)."""
        if self.required == 0.0:
            return math.inf if self.available > 0.0 else math.nan
        return self.available / self.required


COLUMNS = ("controller", "joint", "condition", "available", "required", "ratio", "holds")


def _gain(gains: dict[str, Any], name: str) -> FloatArray:
    return np.broadcast_to(np.asarray(gains[name], dtype=float), (3,))


def _mass_diag(result: Any, mask: Any) -> FloatArray:
    """(n, 3): the nominal model's M̂_jj at the window's recorded states (M is diagonal)."""
    from cyltrack.model.dynamics import mass_diag_s

    model = result.delta_inputs[1]
    x3 = np.asarray(result.q, dtype=np.float64)[mask, 2]
    # the engine's scalar formula on the whole column at once (its Python source, elementwise
    # numpy: the same operations in the same order, so the same values as a call per sample)
    m1, m2, m3 = mass_diag_s.py_func(model, x3)
    return np.stack(np.broadcast_arrays(m1, m2, m3), axis=1).astype(np.float64)


def margins(result: Any, window: tuple[float, float] | None = None) -> list[Margin]:
    """The law's robustness conditions on ``result`` over ``window`` (s; default: the whole
    run), one :class:`Margin` per condition and joint; empty for laws that state none or for a
    run whose Δ is not recorded (``result.delta`` is None)."""
    delta = result.delta
    ctrl = result.config.get("controller", {})
    name, gains = ctrl.get("name", ""), ctrl.get("gains", {})
    if delta is None or not len(result.t):
        return []
    mask = window_mask(np.asarray(result.t), window)  # the samples the metrics score
    d = np.asarray(delta)[mask]
    dmax = np.max(np.ascontiguousarray(np.abs(d).T), axis=1)  # by rows: 10× faster, exact
    out: list[Margin] = []

    def add(j: int, cond: str, avail: float, req: float, holds: bool | None = None) -> None:
        ok = bool(avail > req) if holds is None else holds
        out.append(Margin(name, j + 1, cond, float(avail), float(req), ok))

    if name == "smc":
        k = _gain(gains, "k")
        for j in range(3):
            add(j, "K > max|Δ|", k[j], dmax[j])
    elif name == "asmc-nn":
        k = _gain(gains, "k")
        tau_nn = np.stack([result.diag[f"tau_nn{j + 1}"] for j in range(3)], axis=1)[mask]
        res = np.max(np.abs(d - tau_nn), axis=0)
        for j in range(3):
            add(j, "K > max|Δ − τ_NN|", k[j], res[j])
    elif name in ("smc-paper", "asmc-nn-paper"):
        k = _gain(gains, "k")
        for j in range(3):
            add(j, "K > max|Δ| (printed sign: the switch pushes s away)", -k[j], dmax[j],
                holds=False)
    elif name == "asmc-gain":
        khat = np.stack([result.diag[f"K{j + 1}"] for j in range(3)], axis=1)[mask]
        for j in range(3):
            add(j, "K̂(t) > |Δ(t)|", float(np.min(khat[:, j])), dmax[j],
                holds=bool(np.all(khat[:, j] > np.abs(d[:, j]))))
    elif name == "fsmc":
        k = _gain(gains, "k")
        for j in range(3):
            add(j, "K ū > max|Δ|", k[j] * FSMC_U_MAX, dmax[j])
    elif name == "stsmc":
        k1, k2 = _gain(gains, "k1"), _gain(gains, "k2")
        mhat = _mass_diag(result, mask)
        m = np.max(mhat, axis=0)
        t = np.asarray(result.t)[mask]
        rho = d / mhat
        c = (np.max(np.abs(np.diff(rho, axis=0) / np.diff(t)[:, None]), axis=0)
             if t.shape[0] >= 2 else np.zeros(3))
        for j in range(3):
            alpha, lam = k2[j] / m[j], k1[j] / m[j]
            add(j, "k2/M̂ > C (C = max|d(Δ/M̂)/dt|)", alpha, c[j])
            need = (math.sqrt(4.0 * c[j] * (alpha + c[j]) / (alpha - c[j])) if alpha > c[j]
                    else math.inf)
            add(j, "(k1/M̂)² ≥ 4C(k2/M̂ + C)/(k2/M̂ − C)", lam, need,
                holds=bool(alpha > c[j] and lam >= need))
    return out


def frame(items: Sequence[Margin], **columns: Any) -> pd.DataFrame:
    """The margins as rows (:data:`COLUMNS`, plus constant ``columns`` such as the scenario)."""
    recs = [{**columns, "controller": x.controller, "joint": x.joint, "condition": x.condition,
             "available": x.available, "required": x.required, "ratio": x.ratio,
             "holds": x.holds} for x in items]
    return pd.DataFrame(recs, columns=[*columns, *COLUMNS])
