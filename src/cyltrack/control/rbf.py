"""The radial-basis-function network the neural laws share.

    φ_i(x) = exp(−‖x − c_i‖² / (2 b²)),  i = 1 … n_c,
    φ_0 = 1  or  φ_0(x) = exp(−‖x_s‖² / (2 b²))  (the bias unit, optional; x_s = s/s_s)
    τ_NN = Wᵀ φ,   W ∈ R^{(n_c + 1) × 3}

x ∈ R⁹ is the normalised (q, q̇, s). The centres are either a seeded Latin hypercube on
[−1.5, 1.5]⁹ (the range J. Liu, *Radial Basis Function Neural Network Control for Mechanical
Systems*, 2013, uses per input: :func:`rbf_centres`) or placed on the run's reference orbit
(:func:`orbit_centres`), with the scales of the run's reference (:func:`run_scales`). What a lane
learns is its row of the law's state: W, output-major, W[i, j] at j m + i, and φ of the period
(m the stored centre count). The centres are constants every lane shares, so they are stored
once, after the packed gains (``Controller.law_gains()``, :func:`nn_constants`),
coordinate-major, c_i[k] at k m + i: every loop runs over the centres with unit stride and
vectorises, and a group of lanes reads one copy of them (a copy per lane, 4.2 KB at 50 centres
with their squared norms, was most of what a 64-lane group moved through the cache each
period). The blocks are placed by :class:`NetworkLayout`. The bias unit, when there is one, is
stored centre n_c (the first after the real ones, the centres rounded up to
``padded(n_c + 1)``): its centre sits at :data:`FAR` like the padding, and its φ is set after
the feature pass (1, or the Gaussian in s alone), so it takes the same update as every other
weight.
Per period and lane, :func:`network_lanes` forms the inputs, then one pass over the centres
gives φ (:func:`features_k`) and one over the weights gives τ_NN and the updated W
(:func:`adapt_k`). These two are compiled with reassociation and fused multiply-add allowed
(``_FAST``) so that LLVM vectorises their sums, and with 512-bit vectors where the CPU has them;
the order it picks is fixed in the binary, so results are deterministic and the same in a batch
as in a single rollout.

φ uses :func:`exp_neg`, an exponential made of multiplications, a polynomial and a power of two
built from its bits, because the compiler can vectorise it over the centres where it cannot
vectorise calls to the C library's ``exp``; it agrees with ``math.exp`` to 5e-16 relative.
"""

from __future__ import annotations

import functools
import math
import struct
from typing import NamedTuple

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic, overload

from cyltrack.control.abi import NO_REFCOUNT
from cyltrack.validation import FloatArray

N_IN = 9


#: what a neural law reports per period
NN_DIAG = ("s1", "s2", "s3", "tau_nn1", "tau_nn2", "tau_nn3", "W_norm")


def rbf_centres(n: int, seed: int) -> FloatArray:
    """n centres in [−1.5, 1.5]⁹, a Latin hypercube seeded by ``seed`` (a fresh array)."""
    return _centres(int(n), int(seed)).copy()


@functools.lru_cache(maxsize=32)
def _centres(n: int, seed: int) -> FloatArray:
    # built once per (n, seed): drawing the hypercube costs more than a whole rollout's setup
    from scipy.stats import qmc  # scipy.stats is slow to import; only a neural law needs it

    c = 3.0 * qmc.LatinHypercube(d=N_IN, seed=seed).random(n) - 1.5
    c.flags.writeable = False
    return c


def _compiles_for_avx512() -> bool:
    """Whether numba compiles for a CPU with 512-bit vectors: NUMBA_CPU_FEATURES if set, else the
    host's features (what numba's code generator uses)."""
    from llvmlite import binding as llb
    from numba.core import config

    feats = getattr(config, "CPU_FEATURES", None)  # set from NUMBA_CPU_FEATURES at import
    if feats is None:
        feats = llb.get_host_cpu_features().flatten()
    return "+avx512f" in feats.split(",")


#: numba compiles for AVX-512 (see :data:`PAD`, :func:`features_k`)
AVX512 = _compiles_for_avx512()

#: the network is stored with its centre count rounded up to a multiple of this. With AVX-512,
#: LLVM vectorises the passes over the centres 8 wide (512-bit vectors, :func:`_wide_vectors`)
#: and interleaves up to 4 vectors in the weight pass, 32 centres an iteration, and does what is
#: left in a slower epilogue: on the Intel Xeon (AVX-512) both passes took 1-8 % longer at 56
#: stored centres than at 64 (``python benchmarks/bench_network.py``, five runs), so 50 centres
#: are stored as 64. Without it (AVX2: 4 doubles a vector, one vector an iteration in both
#: passes) a multiple of 4 leaves no epilogue, and padding centres are work for nothing: on the
#: AMD EPYC (Zen 3) both passes took 172-173 ns a lane and period at 52 stored centres against
#: 181-183 at 56 and 206-216 at 64. The padding changes which sums LLVM forms (fast-math), so
#: the last bits of a neural law's results differ between CPUs with and without AVX-512.
PAD = 32 if AVX512 else 4

#: where the padding centres sit, in every input: ‖x − c‖²/(2b²) is beyond exp_neg's cap for any
#: input the normalisation yields, so their φ is exactly 0, their weights stay 0, and neither τ_NN
#: nor ‖W‖ changes
FAR = 1.0e6


@njit(cache=True, inline="always")
def padded(n):
    """The stored centre count for n centres: n rounded up to a multiple of :data:`PAD`."""
    return -(-n // PAD) * PAD


class NetworkLayout(NamedTuple):
    """Where a network's blocks sit, for ``m`` stored (padded) centres: in a lane's row of the
    law's state (what the lane learns) and in the constants block every lane shares (the
    centres, stored after the law's packed gains); :func:`network_layout` builds it, compiled
    and in plain Python.

    =======  ==========  ======  ===============================================================
    block    in          length  content
    =======  ==========  ======  ===============================================================
    w        state row   3 m     W, output-major: W[i, j] at w + j m + i
    phi      state row   m       φ(x) of this period, from :func:`features_k` to :func:`adapt_k`
    c        constants   9 m     the centres, coordinate-major: c_i[k] at c + k m + i
    c_sq     constants   m       ‖c_i‖², constants of the centres (see :func:`features_k`)
    s_free   constants   1       1.0 if every placed centre's s-coordinates (inputs 7-9) are 0,
                                 as on the orbit (:func:`orbit_centres`), else 0.0
    =======  ==========  ======  ===============================================================

    ``size`` is the state row's length (the end of its last block), ``n_const`` the constants
    block's.
    """

    m: int
    w: int
    phi: int
    size: int
    c: int
    c_sq: int
    s_free: int
    n_const: int


@njit(cache=True, inline="always")
def network_layout(m):
    """The :class:`NetworkLayout` of a network stored with ``m`` centres (``padded(n)``)."""
    return NetworkLayout(m, 0, 3 * m, 4 * m, 0, N_IN * m, (N_IN + 1) * m, (N_IN + 1) * m + 1)


def _stored(n_centres: int, bias: bool) -> NetworkLayout:
    return network_layout(int(padded(int(n_centres) + int(bool(bias)))))


def nn_state(n_centres: int, bias: bool = False) -> FloatArray:
    """A neural law's initial state row, W = 0 (and φ = 0), in the blocks of
    ``network_layout(padded(n_centres + bias))``."""
    return np.zeros(_stored(n_centres, bias).size)


def nn_constants(n_centres: int, seed: int, centres: FloatArray | None = None,
                 bias: bool = False) -> FloatArray:
    """A neural law's constants block (the centres and their ‖c_i‖², :class:`NetworkLayout`),
    the part of ``Controller.law_gains()`` after the packed gains.

    ``centres`` (k × 9, k ≤ n_centres) are the centres to store, else the seeded Latin hypercube
    (:func:`rbf_centres`); the stored centres k … m−1 sit at :data:`FAR` (those not placed, the
    bias unit's at index n_centres, and the padding), so their φ is 0.
    """
    n = int(n_centres)
    lay = _stored(n, bias)
    m = lay.m
    out = np.empty(lay.n_const)
    c = np.full((N_IN, m), FAR)
    placed = _centres(n, int(seed)) if centres is None else np.asarray(centres, dtype=np.float64)
    if placed.ndim != 2 or placed.shape[1] != N_IN or placed.shape[0] > n:
        raise ValueError(f"centres: expected at most {n} rows of {N_IN} coordinates, got shape "
                         f"{placed.shape}")
    c[:, :placed.shape[0]] = placed.T
    out[lay.c:lay.c + N_IN * m] = c.ravel()
    out[lay.c_sq:lay.c_sq + m] = np.sum(c * c, axis=0)
    out[lay.s_free] = 1.0 if np.all(placed[:, 6:] == 0.0) else 0.0
    return out


def weights_view(state: FloatArray, n_centres: int, bias: bool = False) -> FloatArray:
    """Wᵀ (3, n + bias) as a view into a neural law's state row (row j: the weights of output j;
    with ``bias``, the last column is the bias unit's)."""
    lay = _stored(n_centres, bias)
    n = int(n_centres) + int(bool(bias))
    return state[lay.w:lay.w + 3 * lay.m].reshape(3, lay.m)[:, :n]


def centres_view(constants: FloatArray, n_centres: int, bias: bool = False) -> FloatArray:
    """The centres (9, n), coordinate-major, as a view into a neural law's constants block
    (:func:`nn_constants`, the end of ``Controller.law_gains()``)."""
    lay = _stored(n_centres, bias)
    n = int(n_centres)
    return constants[lay.c:lay.c + N_IN * lay.m].reshape(N_IN, lay.m)[:, :n]


# -- the network's geometry from the run's reference -----------------------------------------

#: where the reference does not move (a set-point, a joint held still), it gives no scale: the
#: run's scale is floored at this fraction of the fixed (workspace) one
RUN_SCALE_FLOOR = 0.1

#: farthest-point sampling stops when the next centre would lie closer than this (normalised
#: units) to one already placed: the orbit has fewer distinct points than centres
PLACE_TOL = 1.0e-6


def run_scales(q_d: FloatArray, qd_d: FloatArray, q_s_fixed: FloatArray,
               qd_s_fixed: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(q_c, q_s, q̇_s) of a run's reference sampled on its grid (``q_d``, ``qd_d``: N × 3):

        q_c = (max q_d + min q_d)/2,   q_s = max((max q_d − min q_d)/2, f q_s⁰),
        q̇_s = max(max |q̇_d|, f q̇_s⁰)

    per joint, f = :data:`RUN_SCALE_FLOOR`, q_s⁰ and q̇_s⁰ the fixed scales: the reference's box
    maps to [−1, 1]."""
    q_d, qd_d = np.asarray(q_d, dtype=np.float64), np.asarray(qd_d, dtype=np.float64)
    lo, hi = q_d.min(axis=0), q_d.max(axis=0)
    q_c = 0.5 * (hi + lo)
    q_s = np.maximum(0.5 * (hi - lo), RUN_SCALE_FLOOR * np.asarray(q_s_fixed))
    qd_s = np.maximum(np.abs(qd_d).max(axis=0), RUN_SCALE_FLOOR * np.asarray(qd_s_fixed))
    return q_c, q_s, qd_s


def orbit_centres(points: FloatArray, n: int) -> FloatArray:
    """Up to ``n`` centres on a sampled orbit (``points``: N × d), by farthest-point sampling:
    the first is the point farthest from the orbit's mean, each next the point farthest from
    those chosen (the first such in sample order), until ``n`` are chosen or the next would lie
    within :data:`PLACE_TOL` of one (a degenerate orbit, e.g. a set-point's single point).

    This is Gonzalez's greedy algorithm for the k-centre problem (T. F. Gonzalez, "Clustering to
    minimize the maximum intercluster distance", Theoretical Computer Science 38, 1985): the
    centres cover the orbit within a radius r at most twice the smallest any k centres achieve,
    and no two are closer than r (:func:`covering_radius`)."""
    return orbit_cover(points, n)[0]


def orbit_cover(points: FloatArray, n: int) -> tuple[FloatArray, float]:
    """:func:`orbit_centres` and their :func:`covering_radius`, equal to both bit for bit: the
    greedy pass already holds each point's squared distance to its nearest centre, so the radius
    costs no second pass over the orbit (half of a 10 s run's set-up, measured)."""
    p = np.asarray(points, dtype=np.float64)
    first = int(np.argmax(np.sum((p - p.mean(axis=0)) ** 2, axis=1)))
    chosen = [first]
    d2 = np.sum((p - p[first]) ** 2, axis=1)
    while len(chosen) < n:
        i = int(np.argmax(d2))
        if d2[i] <= PLACE_TOL**2:
            break
        chosen.append(i)
        np.minimum(d2, np.sum((p - p[i]) ** 2, axis=1), out=d2)
    return p[chosen].copy(), float(np.sqrt(d2.max()))


def covering_radius(points: FloatArray, centres: FloatArray) -> float:
    """max over the orbit's points of the distance to the nearest centre (both N × d / k × d)."""
    p = np.asarray(points, dtype=np.float64)
    d2 = np.full(p.shape[0], np.inf)
    for c in np.asarray(centres, dtype=np.float64):
        np.minimum(d2, np.sum((p - c) ** 2, axis=1), out=d2)
    return float(np.sqrt(d2.max()))


def _as_double(bits: int) -> float:
    """The float64 whose bits are ``bits`` modulo 2^64, as int64 arithmetic wraps (compiled:
    one register move)."""
    return float(struct.unpack("<d", struct.pack("<Q", bits % (1 << 64)))[0])


def _as_bits(x: float) -> int:
    """The int64 with the bits of the float64 ``x`` (compiled: one register move)."""
    return int(struct.unpack("<q", struct.pack("<d", x))[0])


@intrinsic
def _bitcast_to_double(typingctx, bits):
    if not isinstance(bits, types.Integer):
        return None

    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


@intrinsic
def _bitcast_to_int(typingctx, x):
    if not isinstance(x, types.Float):
        return None

    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@overload(_as_double)
def _as_double_compiled(bits):
    return lambda bits: _bitcast_to_double(bits)


@overload(_as_bits)
def _as_bits_compiled(x):
    return lambda x: _bitcast_to_int(x)


# Cody–Waite: ln 2 = LN2_HI + LN2_LO with LN2_HI's low 32 mantissa bits zero, so k·LN2_HI is
# exact for the k used here (< 2^11); constants as in fdlibm's exp
_LOG2E = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
#: 1.5·2^52: adding it to 0 ≤ v < 2^51 leaves round(v) in the low mantissa bits, so that the
#: rounding, its value as a double and its place in an exponent field cost one addition, one
#: subtraction and one shift (no conversions between doubles and integers)
_SHIFTER = 6755399441055744.0
#: the largest y for which exp_neg gives exp(−y); beyond, exp(−y) < 3.3e-308 and it gives 0
Y_MAX = 708.0
_ONE_BITS = 1023 << 52


#: exp(x) ≈ Σ_j EXP_POLY[j] x^j on |x| ≤ ln 2 / 2: the interpolant of degree 11 at the 12
#: Chebyshev nodes of [−1.0001 ln 2/2, 1.0001 ln 2/2], solved for at 60 digits with mpmath and
#: rounded to double (tests/test_rbf.py recomputes it). Its own error is below 5e-18 relative, so
#: what is left is the rounding of its evaluation; Taylor's polynomial needs degree 13 for that
EXP_POLY = (1.0, 1.0, 0.5000000000000019, 0.1666666666666668, 0.04166666666648795,
            0.008333333333319589, 0.0013888888952352863, 0.00019841269890076403,
            2.4801485441561313e-05, 2.755724088722987e-06, 2.763265472252779e-07,
            2.5110049204818658e-08)


@njit(cache=True, inline="always")
def exp_neg(y):
    """exp(−y) for −708 ≤ y, without calling the C library (so a loop of it vectorises).

    y = k ln 2 + r with k = round(y / ln 2) and |r| ≤ ln 2 / 2, computed in two parts so r is
    exact to an ulp; exp(−r) by :data:`EXP_POLY`, evaluated by Estrin's scheme; 2^−k built in
    the exponent field. Relative error below 5e-16 for y ≤ :data:`Y_MAX`, where the result is
    at least 3.3e-308 (a normal double); 0 beyond, where exp(−y) is below that (in double
    precision it is a subnormal, or 0 for y ≥ 746): the network's features lose nothing a sum
    with other terms could show.
    """
    yc = min(y, Y_MAX)
    t = yc * _LOG2E + _SHIFTER
    kf = t - _SHIFTER  # k, exactly
    x = (kf * _LN2_HI - yc) + kf * _LN2_LO  # −r
    # Estrin's scheme: pairs of coefficients, then x², x⁴, x⁸, so the longest chain of dependent
    # operations is five deep instead of Horner's eleven. A lane's feature pass is only 13
    # vectors long on AVX2, short enough that the chain's latency, not the arithmetic, bounded
    # it: on the AMD EPYC (Zen 3) the passes took 153-161 ns a lane and period against 173-176
    # with Horner (an ad-hoc comparison in one process), at three more multiplications (the
    # powers of x) and a relative error of at most 4.3e-16 against 2.2e-16 (tests/test_rbf.py)
    c = EXP_POLY
    x2 = x * x
    x4 = x2 * x2
    p = (((c[0] + c[1] * x) + (c[2] + c[3] * x) * x2)
         + ((c[4] + c[5] * x) + (c[6] + c[7] * x) * x2) * x4
         + ((c[8] + c[9] * x) + (c[10] + c[11] * x) * x2) * (x4 * x4))
    # t's bits are those of the shifter plus k, and the shifter's low 12 bits are 0: shifted
    # into the exponent field they give k << 52, so 2^−k is (1023 − k) << 52 (k ≤ 1022)
    v = p * _as_double(_ONE_BITS - (_as_bits(t) << 52))
    return v if y <= Y_MAX else 0.0


#: the function attribute :func:`_wide_vectors` gives the network's passes: LLVM's tuning for
#: many AVX-512 CPUs (Intel's, as this project's benchmark machine reports itself) prefers 256-bit
#: vectors for fear of clock throttling; on the 2-core machine both passes took 121-136 ns a lane
#: with the feature pass marked, 183-184 ns with it unmarked (``python
#: benchmarks/bench_network.py``). Where the CPU has no 512-bit vectors the vectoriser uses
#: the widest it has.
PREFER_VECTOR_WIDTH = '"prefer-vector-width"="512"'


def _wide_vectors() -> None:
    """Mark the compiled function that calls this with :data:`PREFER_VECTOR_WIDTH` and
    ``noinline``; nothing in plain Python (``NUMBA_DISABLE_JIT=1``)."""


@intrinsic
def _mark_wide(typingctx):
    # llvmlite's FunctionAttributes admits only keyword attributes through add(), but it is a
    # set whose members are written verbatim into the definition, where LLVM reads key="value"
    # pairs; inlined into a law, the loop would be vectorised under the law's attributes, hence
    # noinline
    def codegen(context, builder, sig, args):
        attrs = builder.function.attributes
        if isinstance(attrs, set):
            set.add(attrs, PREFER_VECTOR_WIDTH)
            attrs.add("noinline")
        return context.get_dummy_value()

    return types.none(), codegen


# inlined at numba's level, so the intrinsic is lowered inside the caller's own function
@overload(_wide_vectors, inline="always")
def _wide_vectors_compiled():
    return lambda: _mark_wide()


#: :func:`features_k` as two loops (exponents, then φ) rather than one; not with AVX-512, where
#: the fused loop is what was measured (llvm-mca models the split one faster there too, but it has
#: not been timed on an AVX-512 machine)
_SPLIT_FEATURES = not AVX512


#: the network's passes only may reassociate sums and contract a·b + c into one fused
#: multiply-add: that is what lets LLVM vectorise the sums over the centres. They are separate
#: compiled functions (not inlined into the law at numba's level), so these flags reach no other
#: part of a law; the result is deterministic (the same binary sums in the same order every
#: call, in a single rollout as in a batch) and agrees with the plain formulas to ~1e-15
#: relative.
_FAST = {"contract", "reassoc"}

#: features_k is called once a lane and period with two arrays: without reference counting
#: (abi.NO_REFCOUNT), four atomic operations fewer a lane and period. ``python
#: benchmarks/bench_network.py`` on the AMD EPYC, the quietest of six alternated runs each:
#: 133-140 ns a lane and period against 147-148.
@njit(cache=True, fastmath=_FAST, **NO_REFCOUNT)
def features_k(state, lane, n, cst, at, inv2b2, x):
    """φ(x) into the φ block of lane ``lane``'s network (row ``lane`` of ``state``, blocks of
    ``network_layout(n)``, ``n`` its stored, padded, centre count; so also below), for the
    normalised input ``x`` (a 9-tuple), with the centres of the constants block at ``cst[at:]``
    (the law's gains vector and the block's offset in it).

    The exponent is expanded, ‖x − c_i‖²/(2b²) = (‖x‖² + ‖c_i‖²)/(2b²) + Σ_k (−x_k/b²) c_i[k]:
    ten multiply-adds per centre instead of nine subtractions and nine multiply-adds. Its
    rounding error is a few ulps of (‖x‖² + ‖c_i‖²)/(2b²) in absolute terms, which is φ's
    relative error (about 1e-15 for the default width on the normalised workspace); an exponent
    rounded below 0 gives φ a little above 1, as exp_neg is right for y < 0 too. The pass is
    apart from the one over the weights so that its constants (the inputs, the polynomial) stay
    in registers. Where the constants block says ``s_free`` (every placed centre has s = 0, as
    the orbit's do) the three s-terms, all zero for those centres, are not summed: seven
    multiply-adds a centre (on the AMD EPYC, Zen 3, the exponents of 52 centres took 41-46 ns a
    lane against 53-61, an ad-hoc comparison in one process). The padding and the bias unit's
    centre sit at :data:`FAR` (F) in every input, s included; without their s-terms their
    exponent is (Σ_{k≤6} (x_k − F)² + 3F² + ‖x_s‖²)/(2b²) ≥ 3F²/(2b²), beyond :data:`Y_MAX`
    for any input and any width b below 4e4, so their φ stays exactly 0.

    Without AVX-512 (:data:`_SPLIT_FEATURES`) the exponents are one loop and φ another. Fused,
    the loop body on AVX2 is one dependent chain of ~110 cycles (ten multiply-adds, then the
    exponential) per vector of 4 centres, with ~28 constants for 16 vector registers, so the
    out-of-order core holds only 3-4 iterations and waits on latency; apart, each loop is short
    enough to overlap its iterations (the same operations in the same order: the same bits).
    On the AMD EPYC (Zen 3) the pass took 160-168 ns a lane split against 206-216 fused, at 64
    stored centres.
    """
    _wide_vectors()
    lay = network_layout(n)
    oc, ok, ophi = at + lay.c, at + lay.c_sq, lay.phi
    s_free = cst[at + lay.s_free] != 0.0
    x0, x1, x2, x3, x4, x5, x6, x7, x8 = x
    y0 = inv2b2 * (x0 * x0 + x1 * x1 + x2 * x2 + x3 * x3 + x4 * x4 + x5 * x5 + x6 * x6
                   + x7 * x7 + x8 * x8)
    g = -2.0 * inv2b2
    u0, u1, u2, u3, u4, u5 = g * x0, g * x1, g * x2, g * x3, g * x4, g * x5
    u6, u7, u8 = g * x6, g * x7, g * x8
    # s_free is loop-invariant, so LLVM unswitches each loop into a seven- and a ten-term one:
    # the loop with this test took as long as one written without the s-terms (45.6 against
    # 45.7 ns a lane, AMD EPYC, an ad-hoc comparison). The exponent is written out in both
    # loops on purpose: as one inlined helper (tried) the same bits came out, but the function
    # compiled to half the ymm instructions and bench_network's passes took 192-193 ns a lane
    # against 145-184 written out, alternated runs
    if not _SPLIT_FEATURES:
        for i in range(n):
            c = oc + i
            y = (y0 + inv2b2 * cst[ok + i] + u0 * cst[c] + u1 * cst[c + n] + u2 * cst[c + 2 * n]
                 + u3 * cst[c + 3 * n] + u4 * cst[c + 4 * n] + u5 * cst[c + 5 * n])
            if not s_free:
                y += u6 * cst[c + 6 * n] + u7 * cst[c + 7 * n] + u8 * cst[c + 8 * n]
            state[lane, ophi + i] = exp_neg(y)
        return
    # the same arithmetic in two loops: the exponents into the φ block, then φ in place
    for i in range(n):
        c = oc + i
        y = (y0 + inv2b2 * cst[ok + i] + u0 * cst[c] + u1 * cst[c + n] + u2 * cst[c + 2 * n]
             + u3 * cst[c + 3 * n] + u4 * cst[c + 4 * n] + u5 * cst[c + 5 * n])
        if not s_free:
            y += u6 * cst[c + 6 * n] + u7 * cst[c + 7 * n] + u8 * cst[c + 8 * n]
        state[lane, ophi + i] = y
    for i in range(n):
        state[lane, ophi + i] = exp_neg(state[lane, ophi + i])


@njit(cache=True, fastmath=_FAST)
def adapt_k(state, lane, n, a, b):
    """τ_NN_j = Σ_i W[i, j] φ_i with the W *before* the update, then W[:, j] ← a_j W[:, j] +
    b_j φ, for the φ block :func:`features_k` left (``a``, ``b`` 3-tuples). Returns
    (τ_NN_1, τ_NN_2, τ_NN_3, ‖W‖_F²). One pass does the three outputs, so φ_i is loaded once.
    ‖W‖² is summed per output and the three added at the end: one accumulator for all three made
    a chain of three multiply-adds per iteration, which bounded the loop (AVX2, AMD EPYC: 49-54 ns
    a lane at 64 centres against 44-45 with three)."""
    _wide_vectors()
    lay = network_layout(n)
    ow, ophi = lay.w, lay.phi
    a1, a2, a3 = a
    b1, b2, b3 = b
    t1 = t2 = t3 = v1 = v2 = v3 = 0.0
    for i in range(n):
        p = state[lane, ophi + i]
        w = state[lane, ow + i]
        t1 += w * p
        w = a1 * w + b1 * p
        state[lane, ow + i] = w
        v1 += w * w
        w = state[lane, ow + n + i]
        t2 += w * p
        w = a2 * w + b2 * p
        state[lane, ow + n + i] = w
        v2 += w * w
        w = state[lane, ow + 2 * n + i]
        t3 += w * p
        w = a3 * w + b3 * p
        state[lane, ow + 2 * n + i] = w
        v3 += w * w
    return t1, t2, t3, (v1 + v2) + v3


#: the gains :func:`network_scales` reads; a neural law passes their offsets in its own gains,
#: ``G_SCALES = TheirGains.offsets(*SCALES_FIELDS)``
SCALES_FIELDS = ("q_c", "q_s", "qd_s", "s_s", "width")


@njit(cache=True, inline="always")
def network_scales(gains, at):
    """(q_c (3), 1/q_s (3), 1/q̇_s (3), 1/s_s (3), 1/(2b²)) with b the width, from ``gains`` at
    the offsets ``at`` of :data:`SCALES_FIELDS`: read once per law call, so each lane's inputs
    cost multiplications, not divisions."""
    o_qc, o_qs, o_qds, o_ss, o_b = at
    g = gains
    return ((g[o_qc], g[o_qc + 1], g[o_qc + 2]),
            (1.0 / g[o_qs], 1.0 / g[o_qs + 1], 1.0 / g[o_qs + 2]),
            (1.0 / g[o_qds], 1.0 / g[o_qds + 1], 1.0 / g[o_qds + 2]),
            (1.0 / g[o_ss], 1.0 / g[o_ss + 1], 1.0 / g[o_ss + 2]),
            0.5 / (g[o_b] * g[o_b]))


@njit(cache=True, error_model="numpy")
def network_lanes(state, lay, cst, at, sc, q, qd, dt, gamma, sigma, kappa, bias_at, bias_gated,
                  tau_out, diag):
    """τ += τ_NN for every lane, with s read from diag[0:3], where the sliding-mode pass left
    it; τ_NN into diag[3:6] and ‖W‖_F after the update into diag[6]. ``lay`` is the networks'
    :class:`NetworkLayout`, their shared constants block at ``cst[at:]`` (the law's gains, the
    block's offset, checked by ``abi.require_constants``), ``gamma`` the adaptation gains Γ
    (3-tuple), ``bias_at`` the stored index of the bias unit, or −1 for none; its φ is
    exp(−‖s/s_s‖²/(2b²)) if ``bias_gated``, else 1. The update, per output j, is

        W⁺_j = (W_j + dt Γ_j φ s_j) / (1 + dt Γ_j ℓ_j),   ℓ_j = σ + κ |s_j| / s_s,j

    ``sigma`` = ``kappa`` = 0 is the bare gradient law; σ > 0 the σ-modification, κ > 0 the
    e-modification on each joint's own normalised s (see :mod:`.asmc_nn`). The leakage is taken
    implicitly so the discrete update stays stable whatever its size. It is written
    a_j W + b_j φ, with a_j = 1/(1 + dt Γ_j ℓ_j) and b_j = dt Γ_j s_j a_j: one division per
    output, not one per weight (:func:`adapt_k` only sees a and b, so reassociation cannot turn
    the product back into a division per weight).

    Per lane, the inputs x = ((q − q_c)/q_s, q̇/q̇_s, s/s_s) (``sc`` from
    :func:`network_scales`), a and b are formed in registers and passed to the lane's two passes
    over the centres (:func:`features_k`, :func:`adapt_k`): nothing is allocated per period.
    """
    qc, iqs, iqds, iss, inv2b2 = sc
    m = lay.m
    dg1, dg2, dg3 = dt * gamma[0], dt * gamma[1], dt * gamma[2]
    k1, k2, k3 = kappa * iss[0], kappa * iss[1], kappa * iss[2]
    for lane in range(q.shape[1]):
        s1, s2, s3 = diag[0, lane], diag[1, lane], diag[2, lane]
        x = ((q[0, lane] - qc[0]) * iqs[0], (q[1, lane] - qc[1]) * iqs[1],
             (q[2, lane] - qc[2]) * iqs[2], qd[0, lane] * iqds[0], qd[1, lane] * iqds[1],
             qd[2, lane] * iqds[2], s1 * iss[0], s2 * iss[1], s3 * iss[2])
        a1 = 1.0 / (1.0 + dg1 * (sigma + k1 * abs(s1)))
        a2 = 1.0 / (1.0 + dg2 * (sigma + k2 * abs(s2)))
        a3 = 1.0 / (1.0 + dg3 * (sigma + k3 * abs(s3)))
        features_k(state, lane, m, cst, at, inv2b2, x)
        if bias_at >= 0:
            state[lane, lay.phi + bias_at] = (
                exp_neg(inv2b2 * (x[6] * x[6] + x[7] * x[7] + x[8] * x[8])) if bias_gated
                else 1.0)
        t1, t2, t3, w2 = adapt_k(state, lane, m, (a1, a2, a3),
                                 (dg1 * s1 * a1, dg2 * s2 * a2, dg3 * s3 * a3))
        tau_out[0, lane] += t1
        tau_out[1, lane] += t2
        tau_out[2, lane] += t3
        diag[3, lane], diag[4, lane], diag[5, lane] = t1, t2, t3
        diag[6, lane] = math.sqrt(w2)
