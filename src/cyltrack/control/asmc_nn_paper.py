"""ASMC-NN exactly as printed (eqs. 10, 11, 14), kept for the audit.

    τ  = M̂ q̈_d + Ĉ(q, q̇) q̇_d + Ĝ − k s/(ε + |s|) + τ_NN        (eq. 14)
    Ẇ  = γ φ(q, q̇, s) sᵀ                                        (eq. 11)

The switching term has the sign that makes s grow (see :mod:`.smc_paper`) and the adaptation has
no robust modification. The network is the shared one of :mod:`.rbf` ("single output τ_NN" read
as one output per joint) as the paper describes it: fixed input scales (the physical workspace),
a seeded Latin hypercube of centres, one width, no bias unit; :mod:`.asmc_nn` with
``normalise = "fixed"``, ``placement = "hypercube"``, ``width_spacing = 0``, ``bias = false``
has the same network. Ĉ(q, q̇) is the consistent Christoffel matrix (the printed C is ill-typed
here).

gains: lam, k, eps, switch as :mod:`.smc_paper`; gamma, n_centres, width, q_c, q_s, qd_s, s_s,
seed as :mod:`.asmc_nn`. diag: s1-s3, tau_nn1-tau_nn3, W_norm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from cyltrack.control.abi import compile_law, constants_at, require_constants, triple
from cyltrack.control.base import Gains, SwitchingController, Triple
from cyltrack.control.rbf import (
    NN_DIAG,
    SCALES_FIELDS,
    network_lanes,
    network_layout,
    network_scales,
    nn_constants,
    nn_state,
    padded,
)
from cyltrack.control.sliding import SWITCHES
from cyltrack.control.smc_paper import SMC_PAPER_FIELDS, smc_paper_lanes
from cyltrack.model.params import ArmParameters
from cyltrack.validation import FloatArray


@dataclass(frozen=True)
class ASMCNNPaperGains(Gains):
    lam: Triple = (10.0, 10.0, 10.0)
    k: Triple = (50.0, 50.0, 50.0)
    eps: Triple = (0.01, 0.01, 0.01)
    switch: str = "ratio"
    gamma: Triple = (3000.0, 30000.0, 30000.0)
    n_centres: int = 50
    width: float = 3.0
    q_c: Triple = (0.0, 0.375, 0.6)
    q_s: Triple = (math.pi, 0.35, 0.35)
    qd_s: Triple = (2.0, 1.0, 1.0)
    s_s: Triple = (1.0, 1.0, 1.0)
    seed: int = 0
    _positive: ClassVar[tuple[str, ...]] = ("lam", "eps", "n_centres", "width", "q_s", "qd_s",
                                            "s_s")
    _nonnegative: ClassVar[tuple[str, ...]] = ("k", "gamma", "seed")
    _limits: ClassVar[dict[str, str]] = {"n_centres": "centres"}
    _choices: ClassVar[dict[str, tuple[str, ...]]] = {"switch": SWITCHES}


G_GAMMA, G_N_CENTRES = ASMCNNPaperGains.offsets("gamma", "n_centres")
#: where smc_paper_lanes and network_scales find their gains in this law's
G_SMC_PAPER = ASMCNNPaperGains.offsets(*SMC_PAPER_FIELDS)
G_SCALES = ASMCNNPaperGains.offsets(*SCALES_FIELDS)
#: where the network's constants (its centres: rbf.nn_constants) start in ``law_gains()``
G_CONSTANTS = constants_at(ASMCNNPaperGains.packed_size())


@compile_law
def asmc_nn_paper_law(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    lay = network_layout(padded(int(gains[G_N_CENTRES])))
    require_constants(gains, G_CONSTANTS, lay.n_const)
    sc = network_scales(gains, G_SCALES)
    # the printed SMC part for every lane (smc-paper's own code), then each lane's network on top
    smc_paper_lanes(q, qd, q_d, qd_d, qdd_d, gains, G_SMC_PAPER, model, tau_out, diag)
    network_lanes(state, lay, gains, G_CONSTANTS, sc, q, qd, dt, triple(gains, G_GAMMA), 0.0,
                  0.0, -1, False, tau_out, diag)


class ASMCNNPaper(SwitchingController):
    """The printed ASMC-NN (see the module docstring)."""

    name = "asmc-nn-paper"
    gains_type = ASMCNNPaperGains
    law = staticmethod(asmc_nn_paper_law)
    delta_form = "printed"
    diag_names = NN_DIAG

    def initial_state(self, model: ArmParameters, dt: float) -> FloatArray:
        return nn_state(self.gains.n_centres)  # type: ignore[attr-defined]

    def constants(self) -> FloatArray:
        """The network's centres, the seeded hypercube (:func:`~cyltrack.control.rbf.nn_constants`),
        shared by every lane."""
        g = self.gains
        return nn_constants(g.n_centres, g.seed)  # type: ignore[attr-defined]
