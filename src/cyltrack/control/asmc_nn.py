"""ASMC-NN: sliding-mode control with an adaptive RBF network, corrected.

    τ     = M̂ q̈_r + Ĉ(q, q̇) q̇_r + Ĝ + F̂ + K_D s + K·sw(s) + τ_NN          (eqs. 8, 10, 14)
    τ_NN  = Wᵀ φ(x),  φ_i(x) = exp(−‖x − c_i‖² / (2 b²)),  i = 1 … n_c,  and the bias unit φ_0
    x     = ((q − q_c)/q_s, q̇/q̇_s, s/s_s) ∈ R⁹                             (inputs q, q̇, s)
    Ẇ_j   = Γ_j (φ s_j − ℓ_j W_j),  j = 1, 2, 3                            (eq. 11, corrected)

s = ė + λe with e = q_d − q (eq. 3), q̇_r = q̇_d + λe, q̈_r = q̈_d + λė. W is (n_c + 1) × 3: one
output per joint (the paper's "single output τ_NN" read per joint), W_j its column. On the
nominal model the error obeys M ṡ + C s = −K_D s − K sw(s) − τ_NN + Δ, with Δ the torque the
nominal model misses (mass error, friction, disturbance), so τ_NN learns Δ; with
V = ½ sᵀMs + ½ Σ_j W̃_jᵀW̃_j/Γ_j the update Γ_j φ s_j cancels the cross term (Slotine & Li 1991,
ch. 9; J. Liu, *Radial Basis Function Neural Network Control for Mechanical Systems*, Springer
2013, ch. 3-4). The leakage ℓ_j keeps W bounded under persistent disturbance and approximation
error (F. L. Lewis, S. Jagannathan & A. Yesildirek, *Neural Network Control of Robot
Manipulators and Nonlinear Systems*, 1999; P. Ioannou & J. Sun, *Robust Adaptive Control*, 1996,
§8.5):

- ``e-mod``      ℓ_j = κ |s_j| / s_s,j  (e-modification per joint, below)
- ``sigma``      ℓ_j = σ                (σ-modification)
- ``projection`` ℓ_j = 0, W projected back onto ‖W‖_F ≤ W_max after every update
- ``none``       ℓ_j = 0 (the bare gradient law; W can drift)

**The bias unit** (``bias``): ``"constant"``, φ_0 = 1, one more weight per joint, an adaptive
constant (a constant disturbance, a gravity error) that holds where the features vanish, off
the orbit; ``"surface"``, φ_0 = exp(−‖s/s_s‖²/(2b²)), the same on the sliding surface but off
while s is far from it, as a centre with s-coordinates 0 and no (q, q̇) dependence would be: it
does not integrate the large s of a saturated start (φ_0 = 1 does, and must unlearn it after);
``"none"``. With the bias unit alone and a constant Δ_j the equilibrium is s_j = 0, W_0,j = Δ_j
(tests/test_network.py).

**The e-modification per joint, on normalised s.** K. S. Narendra & A. M. Annaswamy, "A new
adaptive law for robust adaptation without persistent excitation", IEEE Trans. Automatic
Control 32(2), 1987, leak the weights at a rate proportional to the error, κ‖e‖Γ W, so the
leakage vanishes as the error does (no bias at convergence, unlike σ-mod) yet bounds W when the
error is not small. Here output j's weights are driven by s_j alone, so they leak with s_j
alone, measured in the run's velocity scale s_s,j of that joint. With Δ_j = W*_jᵀφ + ε_j
(|ε_j| ≤ ε̄_j, ‖W*_j‖ ≤ W̄_j) and W̃_j = W_j − W*_j,

    V̇ = −sᵀK_D s − Σ_j K_j s_j sw(s_j) + Σ_j (s_j ε_j − ℓ_j W̃_jᵀ W_j)
      ≤ Σ_j |s_j| [ −k_D,j |s_j| + ε̄_j − (κ/s_s,j) ‖W̃_j‖ (‖W̃_j‖ − W̄_j) ]

(−W̃ᵀW = −‖W̃‖² − W̃ᵀW* ≤ −‖W̃‖(‖W̃‖ − W̄)), and each joint's bracket is negative once
|s_j| > (ε̄_j + κ W̄_j²/(4 s_s,j))/k_D,j or ‖W̃_j‖ > W̄_j/2 + (W̄_j²/4 + ε̄_j s_s,j/κ)^½: s and W are
uniformly bounded, joint by joint, with no persistent excitation. The former ℓ = κ‖s‖ over all
joints added rad/s to m/s and let one joint's transient leak every joint's weights. The
discrete update below keeps ‖W_j‖ ≤ s_s,j F/κ at every period, F = max ‖φ‖ (from W = 0: if it
holds, (‖W_j‖ + dt Γ_j F |s_j|)/(1 + dt Γ_j κ |s_j|/s_s,j) ≤ s_s,j F/κ), so
|τ_NN,j| ≤ s_s,j F²/κ: κ is the inverse of the torque the network may supply per unit of the
joint's velocity scale. That bound is in each joint's own torque unit, so one κ bounds the
joints in proportion to their velocity scales, not their torques; κ is chosen for the joint
that needs most (the default's bound is far above every scenario's Δ).

**The network from the run** (``normalise = "run"``, ``placement = "orbit"``; what
:meth:`ASMCNN.for_run` fills in before a run, recorded in the result's config): q_c, q_s, q̇_s
from the box of the run's reference (:func:`~cyltrack.control.rbf.run_scales`) and s_s = q̇_s;
the n_c centres on the reference's orbit in the normalised (q, q̇) space, s-coordinates 0 (on the
orbit s ≈ 0 after the transient), by farthest-point sampling
(:func:`~cyltrack.control.rbf.orbit_centres`); the width b = ρ r from the orbit's covering
radius r by the centres (every orbit point within r of a centre, no two centres closer than r).
Tying the width to the centres' spacing follows R. M. Sanner & J.-J. E. Slotine, "Gaussian
networks for direct adaptive control", IEEE Trans. Neural Networks 3(6), 1992 (a mesh of
centres, the Gaussians' width set by its spacing); the ratio ρ is the scan's (below):
widths of the order of the spacing, which approximate smoothly between centres, measured worse
here than narrow ones. A 9-D box of 50 centres, as before, puts few of them near a 1-D orbit:
on physical/mismatch its regressor had about 5 effective features of 50, condition 7.8e8; the
orbit's has 50 of 50, condition 1.1 (:func:`cyltrack.control.regressor.regressor_stats`), at the
default's narrow width, whose features barely overlap.
``normalise = "fixed"`` uses the gains' q_c, q_s, qd_s, s_s; ``placement = "hypercube"`` a seeded
Latin hypercube on [−1.5, 1.5]⁹ (Liu 2013 spreads centres over [−1.5, 1.5] per input);
``width_spacing = 0`` the gains' width. A controller not prepared for a run (its law called
directly) has the gains' values and the hypercube.

The update is Euler at the control period, applied after τ is computed, with the leakage taken
implicitly, W⁺_j = (W_j + dt Γ_j φ s_j)/(1 + dt Γ_j ℓ_j), so that a large leakage cannot make
the discrete update itself unstable; W starts at 0. The loop it closes is not unconditionally
stable: per period s⁺ = s − dt (k s + τ_NN)/m_j, τ_NN⁺ = τ_NN + dt Γ_j ‖φ‖² s has a root outside
the unit circle once dt Γ_j ‖φ‖² > k, k = K_D,j off the switch's boundary layer (K_D,j + K_j/ε_j
inside it); hence Γ_j < K_D,j/(2 dt) with ‖φ‖² up to 2 (the bias unit and the features).

The SMC part K_D s + K sw(s) is that of :mod:`.smc`, with its ``switch`` and ``discretisation``
(default: the implicit step with ``sign``, chattering-free at any period; :mod:`.sliding`).

=============  =====  ==================  ====================================================
gain           shape  unit                default (how chosen)
=============  =====  ==================  ====================================================
lam … hold     —      as :mod:`.smc`      the same defaults as SMC (``lam`` to ``hold``), so
                                          the network is the only difference between
                                          ``asmc-nn`` and ``smc``; the hold's memory follows
                                          the network's blocks in the state
gamma          (3,)   torque/(φ·s) per s  (2e5, 4e5, 2.8e5) = 0.4 K_D/dt: the network scan of
                                          ``python benchmarks/tune_defaults.py network`` (its
                                          docstring: the objective, four scenarios, the
                                          actuator limits), Γ_j = c K_D,j/dt for c ≤ 0.4,
                                          under the stability bound above; a larger Γ
                                          (1e6) scored better and diverged with
                                          robust = "none"
n_centres      —      —                   50 (an integer ≥ 1; stored, with the bias unit,
                                          rounded up to a multiple of rbf.PAD)
width          —      —                   b = 3.0 on the normalised inputs, where
                                          width_spacing = 0 or fewer than two centres are
                                          placed (a set-point's orbit is one point)
robust         —      —                   "e-mod"
kappa          —      —                   3e-3: the same scan (1e-3 within 0.5 %)
sigma          —      1/s                 0.01 (σ-mod)
w_max          —      torque              1e4 (projection)
q_c, q_s       (3,)   rad, m              centre (0, 0.375, 0.6), scale (π, 0.35, 0.35): the
                                          physical workspace maps to [−1, 1]. With
                                          normalise = "run", the run's; 10 % of these floor
                                          the run's scale (rbf.RUN_SCALE_FLOOR)
qd_s           (3,)   rad/s, m/s          (2, 1, 1); the run's with normalise = "run"
s_s            (3,)   rad/s, m/s          (1, 1, 1); q̇_s with normalise = "run" (an s as
                                          large as the reference's peak speed is one unit)
seed           —      —                   0 (an integer): the hypercube's
normalise      —      —                   "run" (or "fixed")
placement      —      —                   "orbit" (or "hypercube")
width_spacing  —      —                   ρ = 0.125: the same scan (ρ = 0.125 to 1 tried).
                                          With the features off (ρ = 0.01) the objective is
                                          the same (0.355 against 0.357), with the bias unit
                                          off worse than smc (1.26): at these gains the bias
                                          unit does the work. Wider features (ρ = 1) learn
                                          the mismatch best but, learning the exact-model
                                          sinusoid's start, track it up to 60 times worse
bias           —      —                   "constant" (φ_0 = 1): the same scan ("surface"
                                          within 3 % at ρ = 0.25, better at Γ/3 and below)
=============  =====  ==================  ====================================================

diag: s1-s3, tau_nn1-tau_nn3, W_norm (Frobenius, the bias weights included).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from cyltrack.control.abi import compile_law, constants_at, require_constants, triple
from cyltrack.control.base import Gains, SwitchingController, Triple
from cyltrack.control.rbf import (
    N_IN,
    NN_DIAG,
    SCALES_FIELDS,
    covering_radius,
    network_lanes,
    network_layout,
    network_scales,
    nn_constants,
    nn_state,
    orbit_cover,
    padded,
    rbf_centres,
    run_scales,
)
from cyltrack.control.sliding import DISCRETISATIONS, HOLDS, SWITCHES, hold_memory
from cyltrack.control.smc import SMC_FIELDS, smc_lanes
from cyltrack.model.params import ArmParameters
from cyltrack.validation import FloatArray

ROBUST = ("none", "sigma", "e-mod", "projection")
NORMALISE = ("run", "fixed")
PLACEMENT = ("orbit", "hypercube")
BIAS = ("none", "constant", "surface")


@dataclass(frozen=True)
class ASMCNNGains(Gains):
    lam: Triple = (10.0, 10.0, 10.0)
    k: Triple = (50.0, 50.0, 50.0)
    kd: Triple = (500.0, 1000.0, 700.0)
    eps: Triple = (0.01, 0.01, 0.01)
    switch: str = "sign"
    discretisation: str = "implicit"
    hold: str = "midpoint"
    gamma: Triple = (2.0e5, 4.0e5, 2.8e5)
    n_centres: int = 50
    width: float = 3.0
    robust: str = "e-mod"
    kappa: float = 3.0e-3
    sigma: float = 0.01
    w_max: float = 1.0e4
    q_c: Triple = (0.0, 0.375, 0.6)
    q_s: Triple = (math.pi, 0.35, 0.35)
    qd_s: Triple = (2.0, 1.0, 1.0)
    s_s: Triple = (1.0, 1.0, 1.0)
    seed: int = 0
    normalise: str = "run"
    placement: str = "orbit"
    width_spacing: float = 0.125
    bias: str = "constant"
    _positive: ClassVar[tuple[str, ...]] = ("lam", "eps", "n_centres", "width", "w_max", "q_s",
                                            "qd_s", "s_s")
    _nonnegative: ClassVar[tuple[str, ...]] = ("k", "kd", "gamma", "kappa", "sigma", "seed",
                                               "width_spacing")
    _limits: ClassVar[dict[str, str]] = {"n_centres": "centres"}
    _choices: ClassVar[dict[str, tuple[str, ...]]] = {"switch": SWITCHES, "robust": ROBUST,
                                                      "discretisation": DISCRETISATIONS,
                                                      "hold": HOLDS, "normalise": NORMALISE,
                                                      "placement": PLACEMENT, "bias": BIAS}


G_GAMMA, G_N_CENTRES, G_ROBUST, G_KAPPA, G_SIGMA, G_W_MAX, G_BIAS = ASMCNNGains.offsets(
    "gamma", "n_centres", "robust", "kappa", "sigma", "w_max", "bias")
#: where smc_lanes and network_scales find their gains in this law's
G_SMC = ASMCNNGains.offsets(*SMC_FIELDS)
G_SCALES = ASMCNNGains.offsets(*SCALES_FIELDS)
#: where the network's constants (its centres: rbf.nn_constants) start in ``law_gains()``
G_CONSTANTS = constants_at(ASMCNNGains.packed_size())


@compile_law
def asmc_nn_law(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    n = int(gains[G_N_CENTRES])
    bias = int(gains[G_BIAS])
    lay = network_layout(padded(n + 1 if bias > 0 else n))
    require_constants(gains, G_CONSTANTS, lay.n_const)
    rob = int(gains[G_ROBUST])
    sc = network_scales(gains, G_SCALES)
    # the SMC part for every lane (the same code as smc, vectorised across lanes): τ_m + K_D s +
    # K sw(s) into tau_out, s into diag; then each lane's network on top
    # (the hold's memory after the network's blocks, the row's last columns)
    smc_lanes(q, qd, q_d, qd_d, qdd_d, gains, G_SMC, model, dt, state, tau_out, diag)
    sigma = gains[G_SIGMA] if rob == 1 else 0.0
    kappa = gains[G_KAPPA] if rob == 2 else 0.0
    network_lanes(state, lay, gains, G_CONSTANTS, sc, q, qd, dt, triple(gains, G_GAMMA), sigma,
                  kappa, n if bias > 0 else -1, bias == 2, tau_out, diag)
    if rob == 3:
        w_max = gains[G_W_MAX]
        for lane in range(q.shape[1]):
            if diag[6, lane] > w_max:
                scale = w_max / diag[6, lane]
                for i in range(lay.w, lay.w + 3 * lay.m):
                    state[lane, i] *= scale
                diag[6, lane] = w_max


def normalised_orbit(gains: ASMCNNGains, q_d: FloatArray, qd_d: FloatArray) -> FloatArray:
    """The reference's samples as the network's inputs with s = 0: ((q_d − q_c)/q_s,
    q̇_d/q̇_s, 0, 0, 0), N × 9."""
    n = q_d.shape[0]
    return np.hstack([(q_d - np.asarray(gains.q_c)) / np.asarray(gains.q_s),
                      qd_d / np.asarray(gains.qd_s), np.zeros((n, N_IN - 6))])


#: the last few networks :meth:`ASMCNN.for_run` made, by (gains, reference digest, shape)
_FOR_RUN: dict[Any, ASMCNN] = {}
_FOR_RUN_SIZE = 8


class ASMCNN(SwitchingController):
    """The paper's ASMC-NN, corrected (see the module docstring).

    ``centres`` (k × 9, k ≤ n_centres, normalised units) are the network's centres, as
    :meth:`for_run` places them (``placed`` says how, for :meth:`describe`); without, the
    seeded hypercube.
    """

    name = "asmc-nn"
    gains_type = ASMCNNGains
    law = staticmethod(asmc_nn_law)
    delta_form = "corrected"
    diag_names = NN_DIAG

    def __init__(self, gains: Gains | None = None, *, centres: FloatArray | None = None,
                 placed: str = "given", **overrides: Any) -> None:
        super().__init__(gains, **overrides)
        g: ASMCNNGains = self.gains  # type: ignore[assignment]
        c = None
        if centres is not None:
            c = np.array(centres, dtype=np.float64)
            if c.ndim != 2 or c.shape[1] != N_IN or not 1 <= c.shape[0] <= g.n_centres:
                raise ValueError(f"centres: expected 1 to n_centres = {g.n_centres} rows of "
                                 f"{N_IN} coordinates, got shape {c.shape}")
            if not np.all(np.isfinite(c)):
                raise ValueError("centres: must be finite")
            c.flags.writeable = False
        object.__setattr__(self, "centres", c)
        # how the centres came (recorded by describe): "orbit" or "hypercube" from for_run
        object.__setattr__(self, "placed", placed if c is not None else "hypercube")

    def for_run(self, t: FloatArray, q_d: FloatArray, qd_d: FloatArray,
                nominal: Any = None) -> ASMCNN:
        """This controller with the network of the run whose reference, sampled on the run's
        grid ``t``, is ``q_d``, ``qd_d`` (N × 3): the scales (``normalise = "run"``), the
        centres (``placement = "orbit"``) and the width (``width_spacing > 0``) of the module
        docstring. ``nominal`` is not used."""
        g: ASMCNNGains = self.gains  # type: ignore[assignment]
        if g.normalise == "fixed" and g.placement == "hypercube" and g.width_spacing == 0:
            return self
        q_d = np.ascontiguousarray(q_d, dtype=np.float64)
        qd_d = np.ascontiguousarray(qd_d, dtype=np.float64)
        # the network depends on the gains and the sampled reference only: a run's check, its
        # simulation and its report prepare it for the same reference, and the farthest-point
        # placement was most of a run's set-up (~35 ms for 20 s at 1 kHz)
        key = (g, hashlib.blake2b(q_d.tobytes() + qd_d.tobytes(), digest_size=16).digest(),
               q_d.shape)
        hit = _FOR_RUN.get(key)
        if hit is not None:
            return hit
        out = self._for_run(g, q_d, qd_d)
        _FOR_RUN[key] = out
        while len(_FOR_RUN) > _FOR_RUN_SIZE:
            _FOR_RUN.pop(next(iter(_FOR_RUN)))
        return out

    @staticmethod
    def _for_run(g: ASMCNNGains, q_d: FloatArray, qd_d: FloatArray) -> ASMCNN:
        if g.normalise == "run":
            q_c, q_s, qd_s = run_scales(q_d, qd_d, np.asarray(g.q_s), np.asarray(g.qd_s))
            g = g.replace(q_c=tuple(q_c), q_s=tuple(q_s), qd_s=tuple(qd_s),  # type: ignore
                          s_s=tuple(qd_s))
        orbit = normalised_orbit(g, q_d, qd_d)
        if g.placement == "orbit":
            c, r = orbit_cover(orbit, g.n_centres)
        else:
            c = rbf_centres(g.n_centres, g.seed)
            r = covering_radius(orbit, c) if g.width_spacing > 0 else 0.0
        # a covering radius of 0 (every sample of a short run is a centre) gives no spacing to
        # scale from, nor does a single centre: the gains' width stays
        if g.width_spacing == 0 or c.shape[0] < 2:
            r = 0.0
        if r > 0.0:
            g = g.replace(width=g.width_spacing * r)  # type: ignore
        return ASMCNN(g, centres=c, placed=g.placement)

    def initial_state(self, model: ArmParameters, dt: float) -> FloatArray:
        g: ASMCNNGains = self.gains  # type: ignore[assignment]
        return np.concatenate([nn_state(g.n_centres, bias=g.bias != "none"),
                               hold_memory(g.hold)])

    def constants(self) -> FloatArray:
        """The network's centres (:func:`~cyltrack.control.rbf.nn_constants`), shared by
        every lane: those of :meth:`for_run`, else the seeded hypercube."""
        g: ASMCNNGains = self.gains  # type: ignore[assignment]
        return nn_constants(g.n_centres, g.seed, centres=self.centres,  # type: ignore[attr-defined]
                            bias=g.bias != "none")

    def describe(self) -> dict[str, Any]:
        out = super().describe()
        c = self.centres  # type: ignore[attr-defined]
        out["network"] = {"centres": self.placed,  # type: ignore[attr-defined]
                          "n_placed": int(c.shape[0]) if c is not None else
                          int(self.gains.n_centres)}  # type: ignore[attr-defined]
        return out
