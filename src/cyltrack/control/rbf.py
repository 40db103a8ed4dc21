"""The radial-basis-function network the neural laws share.

    φ_j(x) = exp(−‖x − c_j‖² / (2 b²)),   τ_NN = Wᵀ φ,   W ∈ R^{n_c × 3}

x ∈ R⁹ is the normalised (q, q̇, s). Centres are a seeded Latin hypercube on [−1.5, 1.5]⁹ (the
range J. Liu, *Radial Basis Function Neural Network Control for Mechanical Systems*, 2013, uses per
input). W is stored output-major, W[i, j] at j n + i, and the centres coordinate-major, c_i[k]
at k n + i, so that every loop runs over the centres with unit stride and vectorises. The
network's loops are compiled with reassociation and fused multiply-add allowed (``_FAST``) so that
LLVM vectorises their sums; the order it picks is fixed in the binary, so results are
deterministic and the same in a batch as in a single rollout.

φ uses :func:`exp_neg`, an exponential made of multiplications, a polynomial and a power of two
built from its bits, because the compiler can vectorise it over the centres where it cannot
vectorise calls to the C library's ``exp``; it agrees with ``math.exp`` to about 2e-16 relative.
"""

from __future__ import annotations

import functools
import math
import struct

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic, overload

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


#: the network is stored with its centre count rounded up to a multiple of this: LLVM vectorises
#: a loop over the centres 8 wide (AVX-512; 4 with AVX2) and does what is left one centre at a
#: time, which cost as much as the vector part at n = 50
PAD = 8

#: where the padding centres sit, in every input: ‖x − c‖²/(2b²) is beyond exp_neg's cap for any
#: input the normalisation yields, so their φ is exactly 0, their weights stay 0, and neither τ_NN
#: nor ‖W‖ changes
FAR = 1.0e6


@njit(cache=True, inline="always")
def padded(n):
    """The stored centre count for n centres: n rounded up to a multiple of :data:`PAD`."""
    return -(-n // PAD) * PAD


def nn_state(n_centres: float, seed: float) -> FloatArray:
    """A neural law's initial state, W = 0 and seeded centres; with m = padded(n), layout
    [W (3×m, output-major) | centres (9×m, coordinate-major) | φ (m) | x (9)], the centres
    n … m−1 at :data:`FAR`."""
    n = int(n_centres)
    m = int(padded(n))
    st = np.zeros(m * 3 + m * N_IN + m + N_IN)
    c = np.full((N_IN, m), FAR)
    c[:, :n] = _centres(n, int(seed)).T
    st[3 * m:3 * m + N_IN * m] = c.ravel()
    return st


def weights_view(state: FloatArray, n_centres: float) -> FloatArray:
    """Wᵀ (3, n) as a view into a neural law's state (row j: the weights of output j)."""
    n = int(n_centres)
    m = int(padded(n))
    return state[0:3 * m].reshape(3, m)[:, :n]


def centres_view(state: FloatArray, n_centres: float) -> FloatArray:
    """The centres (9, n), coordinate-major, as a view into a neural law's state."""
    n = int(n_centres)
    m = int(padded(n))
    return state[3 * m:3 * m + N_IN * m].reshape(N_IN, m)[:, :n]


def _power_of_two(e: int) -> float:
    """2^(e − 1023) for 1 ≤ e ≤ 2046: the double whose exponent field is e (mantissa 0)."""
    return float(struct.unpack("<d", struct.pack("<q", e << 52))[0])


@intrinsic
def _bits_as_double(typingctx, bits):
    # reinterpret an int64 as the float64 with the same bits: one register move, vectorisable
    if not isinstance(bits, types.Integer):
        return None

    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


@overload(_power_of_two)
def _power_of_two_compiled(e):
    def impl(e):
        return _bits_as_double(e << 52)

    return impl


# Cody–Waite: ln 2 = LN2_HI + LN2_LO with LN2_HI's low 32 mantissa bits zero, so k·LN2_HI is
# exact for the k used here (< 2^11); constants as in fdlibm's exp
_LOG2E = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10


@njit(cache=True, inline="always")
def exp_neg(y):
    """exp(−y) for y ≥ 0, without calling the C library (so a loop of it vectorises).

    y = k ln 2 + r with k = round(y / ln 2) and |r| ≤ ln 2 / 2, computed in two parts so r is
    exact to an ulp; exp(−r) by its Taylor polynomial of degree 13 (remainder < 5e-18 on
    |r| ≤ 0.35); 2^−k built from its bits, in two halves so that results down to the smallest
    subnormal come out right. Relative error ~2e-16 where the result is normal; 0 for y ≥ 746,
    where exp(−y) rounds to 0 in double precision.
    """
    yc = min(y, 746.0)
    k = int(yc * _LOG2E + 0.5)
    kf = float(k)
    x = (kf * _LN2_HI - yc) + kf * _LN2_LO  # −r
    p = 1.0 / 6227020800.0
    p = p * x + 1.0 / 479001600.0
    p = p * x + 1.0 / 39916800.0
    p = p * x + 1.0 / 3628800.0
    p = p * x + 1.0 / 362880.0
    p = p * x + 1.0 / 40320.0
    p = p * x + 1.0 / 5040.0
    p = p * x + 1.0 / 720.0
    p = p * x + 1.0 / 120.0
    p = p * x + 1.0 / 24.0
    p = p * x + 1.0 / 6.0
    p = p * x + 0.5
    p = p * x + 1.0
    p = p * x + 1.0
    h = k >> 1
    v = (p * _power_of_two(1023 - h)) * _power_of_two(1023 - (k - h))
    return v if y < 746.0 else 0.0


#: the network's loops only may reassociate sums and contract a·b + c into one fused multiply-add:
#: that is what lets LLVM vectorise the sums over the centres. They are separate compiled
#: functions (not inlined into the law at numba's level), so these flags reach no other part of a
#: law; the result is deterministic (the same binary sums in the same order every call, in a single
#: rollout as in a batch) and agrees with the plain formulas to ~1e-15 relative.
_FAST = {"contract", "reassoc"}


@njit(cache=True, fastmath=_FAST)
def features_k(state, n, inv2b2):
    """φ(x) into the state's φ block, for the state's x and centres (layout of :func:`nn_state`,
    ``n`` its stored, padded, centre count; so also below).

    Works on offsets into ``state`` rather than slices (array views inside the per-period law
    cost more than the arithmetic), with the nine inputs held in registers and one unit-stride
    pass over the centres, which the compiler vectorises whatever n is.
    """
    oc = 3 * n
    ophi = oc + N_IN * n
    ox = ophi + n
    x0, x1, x2 = state[ox], state[ox + 1], state[ox + 2]
    x3, x4, x5 = state[ox + 3], state[ox + 4], state[ox + 5]
    x6, x7, x8 = state[ox + 6], state[ox + 7], state[ox + 8]
    for i in range(n):
        c = oc + i
        d2 = ((x0 - state[c]) ** 2 + (x1 - state[c + n]) ** 2 + (x2 - state[c + 2 * n]) ** 2
              + (x3 - state[c + 3 * n]) ** 2 + (x4 - state[c + 4 * n]) ** 2
              + (x5 - state[c + 5 * n]) ** 2 + (x6 - state[c + 6 * n]) ** 2
              + (x7 - state[c + 7 * n]) ** 2 + (x8 - state[c + 8 * n]) ** 2)
        state[ophi + i] = exp_neg(d2 * inv2b2)


@njit(cache=True, fastmath=_FAST)
def outputs_k(state, n):
    """(τ_NN_1, τ_NN_2, τ_NN_3), τ_NN_j = Σ_i W[i, j] φ_i, in one pass over the centres."""
    ophi = 3 * n + N_IN * n
    t1 = t2 = t3 = 0.0
    for i in range(n):
        p = state[ophi + i]
        t1 += state[i] * p
        t2 += state[n + i] * p
        t3 += state[2 * n + i] * p
    return t1, t2, t3


@njit(cache=True, fastmath=_FAST)
def update_k(state, n, s1, s2, s3, dt, gains, ig, leak):
    """W ← (W + dt Γ_j φ s_j) / (1 + dt Γ_j leak) per output j (Γ = gains[ig : ig + 3]);
    returns ‖W‖_F.

    ``leak`` = 0 is the bare gradient law; a leakage (σ or κ‖s‖) is taken implicitly so the
    discrete update stays stable whatever its size.
    """
    ophi = 3 * n + N_IN * n
    # one division per output, not one per weight
    dg1, dg2, dg3 = dt * gains[ig], dt * gains[ig + 1], dt * gains[ig + 2]
    i1, i2, i3 = 1.0 / (1.0 + dg1 * leak), 1.0 / (1.0 + dg2 * leak), 1.0 / (1.0 + dg3 * leak)
    w2 = _update_row(state, 0, ophi, n, dg1 * s1, i1)
    w2 += _update_row(state, n, ophi, n, dg2 * s2, i2)
    w2 += _update_row(state, 2 * n, ophi, n, dg3 * s3, i3)
    return math.sqrt(w2)


@njit(cache=True, inline="always", fastmath=_FAST)
def _update_row(state, o, ophi, n, gs, inv):
    # W[:, j] ← (W[:, j] + gs φ) · inv for the column at state[o : o + n]; returns its Σ W²
    w2 = 0.0
    for i in range(n):
        w = (state[o + i] + gs * state[ophi + i]) * inv
        state[o + i] = w
        w2 += w * w
    return w2


@njit(cache=True, inline="always")
def network_scales(gains, iqc, ib):
    """(q_c (3), 1/q_s (3), 1/q̇_s (3), 1/s_s (3), 1/(2b²)) from gains[iqc : iqc + 12] and the
    width b = gains[ib]: read once per law call, so each lane's inputs cost multiplications, not
    divisions."""
    g = gains
    return ((g[iqc], g[iqc + 1], g[iqc + 2]),
            (1.0 / g[iqc + 3], 1.0 / g[iqc + 4], 1.0 / g[iqc + 5]),
            (1.0 / g[iqc + 6], 1.0 / g[iqc + 7], 1.0 / g[iqc + 8]),
            (1.0 / g[iqc + 9], 1.0 / g[iqc + 10], 1.0 / g[iqc + 11]),
            0.5 / (g[ib] * g[ib]))


@njit(cache=True, inline="always")
def inputs_k(state, n, sc, q, qd, lane, s1, s2, s3):
    """x = ((q − q_c)/q_s, q̇/q̇_s, s/s_s) of lane ``lane`` (column of q, q̇) into the state's
    x block (``state`` is that lane's row); ``sc`` from :func:`network_scales`."""
    qc, iqs, iqds, iss, _ = sc
    ox = 3 * n + N_IN * n + n
    for j in range(3):
        state[ox + j] = (q[j, lane] - qc[j]) * iqs[j]
        state[ox + 3 + j] = qd[j, lane] * iqds[j]
    state[ox + 6] = s1 * iss[0]
    state[ox + 7] = s2 * iss[1]
    state[ox + 8] = s3 * iss[2]


@njit(cache=True, inline="always")
def network_k(state, n, sc, q, qd, lane, s1, s2, s3):
    """τ_NN = Wᵀφ(x) for x = normalised (q, q̇, s) of lane ``lane``, whose state row is
    ``state``: inputs, features and outputs in one call; ``sc`` from :func:`network_scales`."""
    inputs_k(state, n, sc, q, qd, lane, s1, s2, s3)
    features_k(state, n, sc[4])
    return outputs_k(state, n)


@njit(cache=True, inline="always")
def add_network(state, n, sc, q, qd, lane, tau_out, diag):
    """τ += τ_NN for lane ``lane`` (state row ``state``), with s read from diag[0:3], where the
    sliding-mode pass left it; τ_NN into diag[3:6]. Returns s."""
    s1, s2, s3 = diag[0, lane], diag[1, lane], diag[2, lane]
    t1, t2, t3 = network_k(state, n, sc, q, qd, lane, s1, s2, s3)
    tau_out[0, lane] += t1
    tau_out[1, lane] += t2
    tau_out[2, lane] += t3
    diag[3, lane], diag[4, lane], diag[5, lane] = t1, t2, t3
    return s1, s2, s3
