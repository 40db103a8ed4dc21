"""The closed loop, once: sample, control (zero-order hold), integrate (RK4), check, save.

One source, :func:`_run`, advances ``L`` closed loops (*lanes*) in lockstep. It is compiled
twice, with ``L`` a constant: :func:`rollout_one` (L = 1: a single rollout, ``cyltrack.simulate``)
and :func:`rollout_group` (L = :data:`LANES`: a group of a batch, ``cyltrack.simulate_batch``).
What a run saves is an argument, as diffrax's ``SaveAt``: the trajectory (``rec_*`` arrays with
one row per rollout, or none), the metrics accumulated as the run goes (``out_metrics``, or
none), or both.

One control period k (t_k = k·dt), for every live lane:

1. stop the lane if its true state (q_k, q̇_k) is non-finite or outside its divergence bounds
   (q_lo ≤ q ≤ q_hi, |q̇| ≤ q̇_max); record it, and any joint outside the plant's joint limits
   [q_min, q_max] (a *joint-limit event*: first sample, deepest excursion, samples outside);
2. the law sees the measured state q_k + n_q[k], q̇_k + n_q̇[k] and the reference at t_k and
   writes the commanded torque, once for all lanes (the lane ABI of
   :mod:`cyltrack.control.abi`); stop a lane whose command is non-finite or beyond its bound;
3. the command computed ``delay`` periods earlier (zero before the first) is clipped to the
   lane's ``±tau_limit`` (``inf``: no saturation) and held over [t_k, t_k+1), plus the
   disturbance d[k] · scale;
4. the plant M q̈ + C q̇ + G + F = τ + d (+ the end stops' force, when the plant has end stops:
   :func:`end_stop_force`) is integrated by ``substeps`` classical RK4 steps (:func:`rk4_step`'s
   stages, a pass over the lanes each that LLVM vectorises across lanes: :func:`rk4_lanes`).

Every limit is per rollout (a row of ``limits``, layout ``LIM_*``): saturation, divergence
bounds, joint limits and end stops, so a batch of plants with different limits runs each
rollout with its own, as its single rollout does.

The law runs at t_0 … t_{n−1}; the last sample t_n repeats the last command. A lane that stops
is flagged with its period, joint and reason (``status`` row: rows recorded, diverged, joint
1-3, reason code of :data:`REASONS`; the joint is the one that broke its check by most,
:func:`_check_state`) and idles: its plant is parked at rest with zero input, so
its arithmetic stays finite, while the other lanes go on. A group of fewer than L rollouts (the
ragged end of a batch) fills the spare lanes with idle copies of its first rollout.

Every lane performs the same IEEE-754 operations in the same order whatever L and whatever lane
it is in (numba compiles without fast-math here, so LLVM neither reassociates nor contracts into
FMA; vector ``add``/``mul``/``div`` round each element as their scalar forms do): rollout i of a
batch equals the single rollout with the same inputs bit for bit. Divisions follow IEEE
(``error_model="numpy"``): a ZeroDivisionError branch per division would keep the lane loops
from vectorising, and a division by zero gives a non-finite state, which is flagged.

The lanes' state is a *bank* ``S``: one flat array of :data:`NROWS` rows of L (row r, lane l at
r·L + l): the packed plant parameters (rows ``ROW_P`` + the ``P_*`` layout of
:mod:`cyltrack.model.params`), the state θ1, q2, q3, θ̇1, q̇2, q̇3 (``ROW_X``), the held input
(``ROW_U``: applied torque plus disturbance), the applied torque (``ROW_T``), the metric sums
(``ROW_ACC``), the lane's limits (``ROW_LIM``, the ``LIM_*`` layout), its joint-limit events
(``ROW_EV``) and the RK4 stages' scratch (``ROW_K``). Rows a constant L apart let LLVM prove
them disjoint, so the lane loops vectorise without run-time alias checks.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit, prange, types

from cyltrack.control.abi import CACHE_LINE, LAW_TYPE, compiled_to
from cyltrack.model.dynamics import accel_s
from cyltrack.model.params import P_COUL, P_SIZE

#: rollouts a batch advances together. LLVM vectorises the engine's loops over lanes (the plant
#: integration, the checks, the metrics) and a law's loop over its lanes 4 (AVX2) or 8 (AVX-512)
#: wide, interleaved; more lanes share each period's fixed costs (the law call, the reference
#: sample, loop set-up: ~340 ns a period with SMC, fitting a + b·L to ``bench_lanes.py --lanes
#: 16,64``) until the bank (~54 KB at 64) and the laws' state leave the caches. On the AMD EPYC
#: (Zen 3, AVX2, 32 KiB L1d), one group on one core, ns per lane and period (``python
#: benchmarks/bench_lanes.py --lanes 32,64,128``, two runs): SMC 33.4-34.1 at 32 lanes,
#: 26.6-26.8 at 64, 24.4-24.8 at 128; ASMC-NN 205-213, 194-202, 196-208. 128 would be 8 %
#: faster for SMC only, and a batch's default chunk of 512 rollouts would then be four groups,
#: not eight, for two threads to share.
LANES = 64


#: reason codes in a ``status`` row
REASONS = {
    0: "",
    1: "non-finite state",
    2: "q beyond its bound",
    3: "|qd| beyond its bound",
    4: "non-finite torque command",
    5: "|tau| command beyond its bound",
}

#: the metrics the engine accumulates, per joint, over samples w0 … n (rows of ``out_metrics``)
BATCH_METRICS = ("rmse", "max_abs_error", "iae", "ise", "itae", "control_energy", "rms_tau",
                 "peak_tau", "chattering")

#: rows of a bank: plant parameters, state, held input, applied torque, then the running sums of
#: the metrics, for joint j at ROW_ACC + j·ACC_N + ACC_*
ROW_P = 0
ROW_X = ROW_P + P_SIZE
ROW_U = ROW_X + 6
ROW_T = ROW_U + 3
ROW_ACC = ROW_T + 3
ACC_SE, ACC_ST2, ACC_MX, ACC_PK, ACC_IA, ACC_ITA, ACC_TV = range(7)  # sums and maxima
ACC_U = 7  # the previous sample's τ
ACC_A0, ACC_E20, ACC_U20 = range(8, 11)  # the first sample's |e|, e², τ² (for the trapezoids)
ACC_N = 11
ROW_LIM = ROW_ACC + 3 * ACC_N

#: columns of a rollout's row of ``limits`` (and rows of the bank from ``ROW_LIM``), 3 each:
#: saturation (inf: none); divergence bounds q_lo, q_hi, |q̇| max, |τ command| max; joint
#: limits q_min, q_max; end stops' stiffness and damping (0: no end stop)
LIM_TAU, LIM_QLO, LIM_QHI, LIM_QD, LIM_CMD, LIM_JLO, LIM_JHI, LIM_KS, LIM_CS = range(0, 27, 3)
NLIM = 27
ROW_EV = ROW_LIM + NLIM
#: a joint's event sums (``out_events[i, j]``): first sample outside its limits (−1: none), the
#: deepest excursion beyond them (rad, m), the samples outside
EV_FIRST, EV_DEPTH, EV_COUNT = range(3)
#: the staged RK4's scratch (:func:`rk4_lanes`): a stage's velocity (3) and q3, and the running
#: sums of the stages' velocities and accelerations (3 each)
ROW_K = ROW_EV + 9
K_V, K_Z, K_SX, K_SV = 0, 3, 4, 7
NROWS = ROW_K + 10

if P_SIZE != 14:  # pragma: no cover - _plant below reads the 14 packed parameters by position
    raise ImportError(f"cyltrack.sim.engine: _plant reads 14 packed parameters, P_SIZE = {P_SIZE}")


@njit(cache=True)
def aligned_rows(rows, cols):
    """An uninitialised (rows, cols) C-contiguous float64 array whose data starts on a
    :data:`CACHE_LINE` boundary (and so does every row when cols is a multiple of 8).

    For a law's state: a vector load that straddles two cache lines costs about two, and numpy
    and numba align arrays to 16 or 32 bytes only (``python benchmarks/bench_network.py``
    compares the two).
    """
    buf = np.empty(rows * cols + CACHE_LINE // 8)
    k = ((-buf.ctypes.data) % CACHE_LINE) // 8
    return buf[k:k + rows * cols].reshape((rows, cols))


def bank(P: np.ndarray, X: np.ndarray, U: np.ndarray) -> np.ndarray:
    """The flat bank of L lanes from packed plants ``P`` (L, P_SIZE), states ``X`` (L, 6) and
    inputs ``U`` (L, 3): row r of the stacked transposes at r·L … r·L + L − 1 (the other rows 0).
    """
    L = np.shape(P)[0]
    shapes = {"P": (P, P_SIZE), "X": (X, 6), "U": (U, 3)}
    for name, (a, w) in shapes.items():
        if np.shape(a) != (L, w):
            raise ValueError(f"{name}: expected shape ({L}, {w}), got {np.shape(a)}")
    S = np.zeros(NROWS * L)
    S[:(ROW_T) * L] = np.concatenate([np.asarray(P, dtype=np.float64).T,
                                      np.asarray(X, dtype=np.float64).T,
                                      np.asarray(U, dtype=np.float64).T]).ravel()
    return S


@njit(cache=True, inline="always")
def _at(L, row, lane):
    return row * L + lane


@njit(cache=True, inline="always")
def _plant(S, L, lane):
    # the lane's packed parameters as a tuple: values in registers for accel_s
    b = ROW_P * L + lane
    return (S[b], S[b + L], S[b + 2 * L], S[b + 3 * L], S[b + 4 * L], S[b + 5 * L],
            S[b + 6 * L], S[b + 7 * L], S[b + 8 * L], S[b + 9 * L], S[b + 10 * L],
            S[b + 11 * L], S[b + 12 * L], S[b + 13 * L])


@njit(cache=True, inline="always")
def rk4_first(p, x3, v, u, hh, coulomb):
    """RK4's first stage from (q3, q̇ = v) under the input u (3-tuples), hh = h/2: a = q̈, then
    (the second stage's velocity b = v + hh a, its q3 + hh v3, the velocity sum v + 2b, the
    acceleration sum a). One stage a function, so that :func:`rk4_step` (all four in one
    body) and :func:`rk4_lanes` (a loop over the lanes a stage) are one source."""
    a1, a2, a3 = accel_s(p, x3, v[0], v[1], v[2], u[0], u[1], u[2], coulomb)
    b1, b2, b3 = v[0] + hh * a1, v[1] + hh * a2, v[2] + hh * a3
    return ((b1, b2, b3), x3 + hh * v[2], (v[0] + 2.0 * b1, v[1] + 2.0 * b2, v[2] + 2.0 * b3),
            (a1, a2, a3))


@njit(cache=True, inline="always")
def rk4_mid(p, x3, v, u, w, z, sx, sv, c, wt, coulomb):
    """The second (c = h/2, wt = 2) or third (c = h, wt = 1) stage: a = q̈ at the stage's
    velocity w and q3 = z, then (the next stage's velocity n = v + c a, its q3 + c w3, the sums
    sx + wt n and sv + 2a)."""
    a1, a2, a3 = accel_s(p, z, w[0], w[1], w[2], u[0], u[1], u[2], coulomb)
    n1, n2, n3 = v[0] + c * a1, v[1] + c * a2, v[2] + c * a3
    return ((n1, n2, n3), x3 + c * w[2], (sx[0] + wt * n1, sx[1] + wt * n2, sx[2] + wt * n3),
            (sv[0] + 2.0 * a1, sv[1] + 2.0 * a2, sv[2] + 2.0 * a3))


@njit(cache=True, inline="always")
def rk4_last(p, x, v, u, w, z, sx, sv, h6, coulomb):
    """The fourth stage's q̈ = g at (w, z), then the new (q, q̇) = (x + h6 sx, v + h6 (sv + g)),
    h6 = h/6."""
    g1, g2, g3 = accel_s(p, z, w[0], w[1], w[2], u[0], u[1], u[2], coulomb)
    return ((x[0] + h6 * sx[0], x[1] + h6 * sx[1], x[2] + h6 * sx[2]),
            (v[0] + h6 * (sv[0] + g1), v[1] + h6 * (sv[1] + g2), v[2] + h6 * (sv[2] + g3)))


def _rk4_step(p, x1, x2, x3, v1, v2, v3, u1, u2, u3, h, coulomb):
    """One classical RK4 step of length h of the plant ``p`` (packed parameters, array or tuple)
    from (q, q̇) under the held input u; returns the new (q1, q2, q3, q̇1, q̇2, q̇3).

    θ1 and q2 never enter M, C or G: only q3 is carried through the stages. ``coulomb`` as in
    :func:`cyltrack.model.dynamics.accel_s`. The stages are :func:`rk4_first`,
    :func:`rk4_mid` (twice) and :func:`rk4_last`.
    """
    hh = 0.5 * h
    v, u = (v1, v2, v3), (u1, u2, u3)
    w, z, sx, sv = rk4_first(p, x3, v, u, hh, coulomb)
    w, z, sx, sv = rk4_mid(p, x3, v, u, w, z, sx, sv, hh, 2.0, coulomb)
    w, z, sx, sv = rk4_mid(p, x3, v, u, w, z, sx, sv, h, 1.0, coulomb)
    x, v = rk4_last(p, (x1, x2, x3), v, u, w, z, sx, sv, h / 6.0, coulomb)
    return x[0], x[1], x[2], v[0], v[1], v[2]


#: the step inlined (the Gymnasium environment's step; the one-step reference that
#: :func:`rk4_lanes`'s stages, which do its operations lane by lane, are tested against) and
#: called (the engine's Coulomb path): numba types and lowers an inlined function again at
#: every call site, and three inlined copies of the step (each with four of accel_s) were most
#: of the engine's compile time
rk4_step = njit(cache=True, inline="always")(_rk4_step)
rk4_step_call = njit(cache=True)(_rk4_step)


@njit(cache=True, inline="always")
def end_stop_force(x, v, lo, hi, k, c):
    """The end stop's force on a joint at x, velocity v, limits [lo, hi], stiffness k and
    damping c: a one-sided Kelvin-Voigt contact (Hunt & Crossley, J. Appl. Mech. 42(2), 1975,
    without their depth-weighted damping). Beyond hi it is −k (x − hi) − c v, beyond lo
    k (lo − x) − c v, each kept to the side that pushes the joint back (a stop never pulls);
    zero inside. With k = c = 0, zero everywhere."""
    if x > hi:
        f = -k * (x - hi) - c * v
        return f if f < 0.0 else 0.0
    if x < lo:
        f = k * (lo - x) - c * v
        return f if f > 0.0 else 0.0
    return 0.0


@njit(cache=True, inline="always")
def _accel_stops(p, x, v, u, stops, coulomb):
    # q̈ with the end stops' force added to the input; x, v, u 3-tuples, stops (lo, hi, k, c)
    lo, hi, k, c = stops
    return accel_s(p, x[2], v[0], v[1], v[2],
                   u[0] + end_stop_force(x[0], v[0], lo[0], hi[0], k[0], c[0]),
                   u[1] + end_stop_force(x[1], v[1], lo[1], hi[1], k[1], c[1]),
                   u[2] + end_stop_force(x[2], v[2], lo[2], hi[2], k[2], c[2]), coulomb)


@njit(cache=True)
def rk4_step_stops(p, x1, x2, x3, v1, v2, v3, u1, u2, u3, h, coulomb, stops):
    """:func:`rk4_step` with the end stops' force (:func:`end_stop_force`), which depends on
    every joint's position, so all three are carried through the stages. ``stops``: the joint
    limits and the stops' stiffness and damping, (lo, hi, k, c), 3-tuples each."""
    hh = 0.5 * h
    u = (u1, u2, u3)
    a1, a2, a3 = _accel_stops(p, (x1, x2, x3), (v1, v2, v3), u, stops, coulomb)
    b1, b2, b3 = v1 + hh * a1, v2 + hh * a2, v3 + hh * a3
    c1, c2, c3 = _accel_stops(p, (x1 + hh * v1, x2 + hh * v2, x3 + hh * v3), (b1, b2, b3), u,
                              stops, coulomb)
    d1, d2, d3 = v1 + hh * c1, v2 + hh * c2, v3 + hh * c3
    e1, e2, e3 = _accel_stops(p, (x1 + hh * b1, x2 + hh * b2, x3 + hh * b3), (d1, d2, d3), u,
                              stops, coulomb)
    f1, f2, f3 = v1 + h * e1, v2 + h * e2, v3 + h * e3
    g1, g2, g3 = _accel_stops(p, (x1 + h * d1, x2 + h * d2, x3 + h * d3), (f1, f2, f3), u,
                              stops, coulomb)
    return (x1 + h / 6.0 * (v1 + 2.0 * b1 + 2.0 * d1 + f1),
            x2 + h / 6.0 * (v2 + 2.0 * b2 + 2.0 * d2 + f2),
            x3 + h / 6.0 * (v3 + 2.0 * b3 + 2.0 * d3 + f3),
            v1 + h / 6.0 * (a1 + 2.0 * c1 + 2.0 * e1 + g1),
            v2 + h / 6.0 * (a2 + 2.0 * c2 + 2.0 * e2 + g2),
            v3 + h / 6.0 * (a3 + 2.0 * c3 + 2.0 * e3 + g3))


@njit(cache=True, inline="always")
def _lim3(S, L, lane, col):
    # the lane's 3 limits from column col of the LIM_* layout
    b = (ROW_LIM + col) * L + lane
    return S[b], S[b + L], S[b + 2 * L]


@njit(cache=True, inline="always")
def _rk4_lane_stops(S, L, lane, h, coulomb):
    X = ROW_X * L + lane
    U = ROW_U * L + lane
    stops = (_lim3(S, L, lane, LIM_JLO), _lim3(S, L, lane, LIM_JHI), _lim3(S, L, lane, LIM_KS),
             _lim3(S, L, lane, LIM_CS))
    (S[X], S[X + L], S[X + 2 * L], S[X + 3 * L], S[X + 4 * L], S[X + 5 * L]) = rk4_step_stops(
        _plant(S, L, lane), S[X], S[X + L], S[X + 2 * L], S[X + 3 * L], S[X + 4 * L],
        S[X + 5 * L], S[U], S[U + L], S[U + 2 * L], h, coulomb, stops)


@njit(cache=True, inline="always")
def has_end_stops(S, L):
    """Whether any lane of the bank has an end stop (a non-zero stiffness or damping)."""
    for lane in range(L):
        for j in range(3):
            if (S[_at(L, ROW_LIM + LIM_KS + j, lane)] != 0.0
                    or S[_at(L, ROW_LIM + LIM_CS + j, lane)] != 0.0):
                return True
    return False


@njit(cache=True, inline="always")
def _row3(S, L, lane, row):
    # the lane's values in rows row … row + 2 of the bank
    b = row * L + lane
    return S[b], S[b + L], S[b + 2 * L]


@njit(cache=True, inline="always")
def _stage_in(S, L, lane):
    # what every stage reads: the plant, q3, q̇ and the held input
    return (_plant(S, L, lane), S[_at(L, ROW_X + 2, lane)], _row3(S, L, lane, ROW_X + 3),
            _row3(S, L, lane, ROW_U))


@njit(cache=True, inline="always")
def _stage_load(S, L, lane):
    # the stage's velocity and q3, and the running sums, kept in the bank between stages
    return (_row3(S, L, lane, ROW_K + K_V), S[_at(L, ROW_K + K_Z, lane)],
            _row3(S, L, lane, ROW_K + K_SX), _row3(S, L, lane, ROW_K + K_SV))


@njit(cache=True, inline="always")
def _stage_store(S, L, lane, w, z, sx, sv):
    b = ROW_K * L + lane
    S[b + K_V * L], S[b + (K_V + 1) * L], S[b + (K_V + 2) * L] = w
    S[b + K_Z * L] = z
    S[b + K_SX * L], S[b + (K_SX + 1) * L], S[b + (K_SX + 2) * L] = sx
    S[b + K_SV * L], S[b + (K_SV + 1) * L], S[b + (K_SV + 2) * L] = sv


@njit(cache=True, inline="always")
def _stage_first(S, L, lane, hh):
    p, x3, v, u = _stage_in(S, L, lane)
    w, z, sx, sv = rk4_first(p, x3, v, u, hh, False)
    _stage_store(S, L, lane, w, z, sx, sv)


@njit(cache=True, inline="always")
def _stage_mid(S, L, lane, c, wt):
    p, x3, v, u = _stage_in(S, L, lane)
    w, z, sx, sv = _stage_load(S, L, lane)
    w, z, sx, sv = rk4_mid(p, x3, v, u, w, z, sx, sv, c, wt, False)
    _stage_store(S, L, lane, w, z, sx, sv)


@njit(cache=True, inline="always")
def _stage_last(S, L, lane, h6):
    p, x3, v, u = _stage_in(S, L, lane)
    w, z, sx, sv = _stage_load(S, L, lane)
    x, v = rk4_last(p, _row3(S, L, lane, ROW_X), v, u, w, z, sx, sv, h6, False)
    X = ROW_X * L + lane
    S[X], S[X + L], S[X + 2 * L] = x
    S[X + 3 * L], S[X + 4 * L], S[X + 5 * L] = v


@njit(cache=True, inline="always")
def _rk4_lane_coulomb(S, L, lane, h):
    # with it: tanh branches on each joint's level, so nothing to vectorise; a call
    X = ROW_X * L + lane
    U = ROW_U * L + lane
    (S[X], S[X + L], S[X + 2 * L], S[X + 3 * L], S[X + 4 * L], S[X + 5 * L]) = rk4_step_call(
        _plant(S, L, lane), S[X], S[X + L], S[X + 2 * L], S[X + 3 * L], S[X + 4 * L],
        S[X + 5 * L], S[U], S[U + L], S[U + 2 * L], h, True)


@njit(cache=True, inline="always")
def has_coulomb(S, L):
    """Whether any lane of the bank has a non-zero Coulomb friction level (then tanh is used)."""
    for lane in range(L):
        for j in range(3):
            if S[_at(L, ROW_P + P_COUL + j, lane)] != 0.0:
                return True
    return False


@njit(cache=True, inline="always")
def rk4_lanes(S, L, h, n, coulomb, stops):
    """``n`` RK4 steps of length h for every lane of the bank, input held (in place); with the
    end stops' force when ``stops`` (:func:`has_end_stops`)."""
    for _ in range(n):
        if stops:
            for lane in range(L):
                _rk4_lane_stops(S, L, lane, h, coulomb)
        elif coulomb:
            for lane in range(L):
                _rk4_lane_coulomb(S, L, lane, h)
        else:
            # no calls, no branches: loops LLVM vectorises across lanes, one per stage. One
            # loop for the whole step was as long as the core's reorder window, so its four
            # dependent stages (each with a division) ran mostly one after another; a loop a
            # stage lets the core overlap lanes. The stages are rk4_step's own (rk4_first,
            # rk4_mid, rk4_last), and a value stored and loaded back is unchanged: the same bits.
            for lane in range(L):
                _stage_first(S, L, lane, 0.5 * h)
            for lane in range(L):
                _stage_mid(S, L, lane, 0.5 * h, 2.0)
            for lane in range(L):
                _stage_mid(S, L, lane, h, 1.0)
            for lane in range(L):
                _stage_last(S, L, lane, h / 6.0)


@njit(cache=True, inline="always")
def accumulate_metrics(S, L, qd_k, k, w0, dt):
    """Add sample k (k ≥ w0) of every lane to its metric sums: with e = q_d − q, a = |e|,
    u = τ and t = (k − w0) dt, Σ e², Σ u², max |e|, max |u|, Σ a, Σ t a and the total variation
    Σ |u − u⁻| (⁻: the previous sample); the first sample's a, e², u² are kept for the
    trapezoids (:func:`finish_metrics`). ``qd_k``: q_d at t_k (3-tuple)."""
    first = k == w0
    for j in range(3):
        b = ROW_ACC + j * ACC_N
        qdj = qd_k[j]
        if first:  # once per run: the trapezoids' first terms, and u⁻ = u so Σ|u − u⁻| += 0
            for lane in range(L):
                e = qdj - S[_at(L, ROW_X + j, lane)]
                u = S[_at(L, ROW_T + j, lane)]
                S[_at(L, b + ACC_A0, lane)] = abs(e)
                S[_at(L, b + ACC_E20, lane)] = e * e
                S[_at(L, b + ACC_U20, lane)] = u * u
                S[_at(L, b + ACC_U, lane)] = u
        tk = (k - w0) * dt
        for lane in range(L):
            e = qdj - S[_at(L, ROW_X + j, lane)]
            a = abs(e)
            u = S[_at(L, ROW_T + j, lane)]
            S[_at(L, b + ACC_SE, lane)] += e * e
            S[_at(L, b + ACC_ST2, lane)] += u * u
            # max(m, x) is x > m ? x : m. Stored as it is, LLVM turns "store a select of the
            # loaded value" into a masked store (vmaskmovpd), which costs more than the rest of
            # the pass on AMD Zen 3; + 0.0 is not that pattern and changes no value here
            # (m, x ≥ +0, never −0)
            S[_at(L, b + ACC_MX, lane)] = max(S[_at(L, b + ACC_MX, lane)], a) + 0.0
            S[_at(L, b + ACC_PK, lane)] = max(S[_at(L, b + ACC_PK, lane)], abs(u)) + 0.0
            S[_at(L, b + ACC_IA, lane)] += a
            S[_at(L, b + ACC_ITA, lane)] += tk * a
            S[_at(L, b + ACC_TV, lane)] += abs(u - S[_at(L, b + ACC_U, lane)])
            S[_at(L, b + ACC_U, lane)] = u


@njit(cache=True, inline="always")
def finish_metrics(S, L, lane, qd_last, m, dt, out):
    """out (9, 3) ← the metrics (:data:`BATCH_METRICS`) of one lane from its sums over the m
    samples w0 … w0 + m − 1, the last of which is the lane's current state and torque
    (``qd_last``: q_d there). The integrals are trapezoids: dt (Σ y − (y_first + y_last)/2)."""
    dur = (m - 1) * dt
    for j in range(3):
        b = ROW_ACC + j * ACC_N
        e = qd_last[j] - S[_at(L, ROW_X + j, lane)]
        u = S[_at(L, ROW_T + j, lane)]
        se = S[_at(L, b + ACC_SE, lane)]
        st2 = S[_at(L, b + ACC_ST2, lane)]
        out[0, j] = math.sqrt(se / m)
        out[1, j] = S[_at(L, b + ACC_MX, lane)]
        out[2, j] = dt * (S[_at(L, b + ACC_IA, lane)] - 0.5 * (S[_at(L, b + ACC_A0, lane)]
                                                               + abs(e)))
        out[3, j] = dt * (se - 0.5 * (S[_at(L, b + ACC_E20, lane)] + e * e))
        out[4, j] = dt * (S[_at(L, b + ACC_ITA, lane)] - 0.5 * (dur * abs(e)))
        out[5, j] = dt * (st2 - 0.5 * (S[_at(L, b + ACC_U20, lane)] + u * u))
        out[6, j] = math.sqrt(st2 / m)
        out[7, j] = S[_at(L, b + ACC_PK, lane)]
        out[8, j] = S[_at(L, b + ACC_TV, lane)] / dur if dur > 0 else 0.0


@njit(cache=True, error_model="numpy")
def trajectory_metrics(dt, w0, q, Qd, tau, out):
    """out (9, 3) ← the metrics of a stored trajectory over samples w0 … N−1, by the engine's
    own accumulator (one lane): what a batch gives for the same rollout, bit for bit."""
    S = np.zeros(NROWS)
    for k in range(w0, q.shape[0]):
        for j in range(3):
            S[ROW_X + j] = q[k, j]
            S[ROW_T + j] = tau[k, j]
        accumulate_metrics(S, 1, (Qd[k, 0], Qd[k, 1], Qd[k, 2]), k, w0, dt)
    last = q.shape[0] - 1
    finish_metrics(S, 1, 0, (Qd[last, 0], Qd[last, 1], Qd[last, 2]), q.shape[0] - w0, dt, out)


@njit(cache=True, inline="always")
def _state_ok(S, L, lane):
    """Whether the lane's state lies within its divergence bounds (q_lo ≤ q ≤ q_hi, |q̇| ≤
    q̇_max; NaN fails every comparison, ±inf lies beyond the finite bounds), and whether a
    joint is outside its joint limits: two flags, without a branch."""
    ok = True
    out = False
    for j in range(3):
        q = S[_at(L, ROW_X + j, lane)]
        v = S[_at(L, ROW_X + 3 + j, lane)]
        ok = ok & ((q >= S[_at(L, ROW_LIM + LIM_QLO + j, lane)])
                   & (q <= S[_at(L, ROW_LIM + LIM_QHI + j, lane)])
                   & (abs(v) <= S[_at(L, ROW_LIM + LIM_QD + j, lane)]))
        out = out | ((q < S[_at(L, ROW_LIM + LIM_JLO + j, lane)])
                     | (q > S[_at(L, ROW_LIM + LIM_JHI + j, lane)]))
    return ok, out


@njit(cache=True, inline="always")
def _scan_state(S, L, live):
    """(whether a live lane's state breaks a divergence bound, whether a live lane has a joint
    outside its limits): branch-free reductions over the lanes in one pass (the common case,
    nothing broken and nothing outside, costs that pass); which lanes, joints and reasons is
    found afterwards (:func:`_check_state`, :func:`_accumulate_events`)."""
    bad = False
    outside = False
    for lane in range(L):
        ok, out = _state_ok(S, L, lane)
        lv = live[lane] != 0.0
        bad = bad | (lv & (not ok))
        outside = outside | (lv & out)
    return bad, outside


@njit(cache=True, inline="always")
def _break_score(x, lo, hi):
    """How far x breaks [lo, hi], to rank the checks a stopped lane breaks: 0 within, 1 NaN,
    2 + the excess in widths beyond (inf for ±inf). NaN ranks lowest because it is what an
    overflow elsewhere leaves behind (inf · 0, inf − inf): a joint driven to ±inf or far beyond
    its bound is the one that broke, not the joint whose arithmetic met its inf."""
    if x != x:
        return 1.0
    if x > hi:
        return 2.0 + (x - hi) / (hi - lo)
    if x < lo:
        return 2.0 + (lo - x) / (hi - lo)
    return 0.0


@njit(cache=True, inline="always")
def _check_state(S, L, lane):
    """(joint, reason) of the check the lane's state breaks by most (:func:`_break_score`;
    ties: the lower joint, q before q̇): reason 1 non-finite, 2 q beyond its bounds, 3 q̇."""
    best, reason, top = -1, 0, 0.0
    for j in range(3):
        q = S[_at(L, ROW_X + j, lane)]
        v = S[_at(L, ROW_X + 3 + j, lane)]
        vb = S[_at(L, ROW_LIM + LIM_QD + j, lane)]
        sq = _break_score(q, S[_at(L, ROW_LIM + LIM_QLO + j, lane)],
                          S[_at(L, ROW_LIM + LIM_QHI + j, lane)])
        sv = _break_score(v, -vb, vb)
        if sq > top:
            best, reason, top = j, 2 if math.isfinite(q) else 1, sq
        if sv > top:
            best, reason, top = j, 3 if math.isfinite(v) else 1, sv
    return best, reason


@njit(cache=True, inline="always")
def _accumulate_events(S, L, live, k):
    """Sample k's joint-limit events of every live lane: for d = max(q_min − q, q − q_max) > 0,
    the samples outside += 1, the deepest excursion max= d, the first sample set once. Run only
    on a sample where :func:`_scan_state` found a joint outside (most runs: never)."""
    for j in range(3):
        for lane in range(L):
            q = S[_at(L, ROW_X + j, lane)]
            d = max(S[_at(L, ROW_LIM + LIM_JLO + j, lane)] - q,
                    q - S[_at(L, ROW_LIM + LIM_JHI + j, lane)])
            pos = (live[lane] != 0.0) & (d > 0.0)
            e = ROW_EV + 3 * j
            S[_at(L, e + EV_COUNT, lane)] += 1.0 if pos else 0.0
            mx = S[_at(L, e + EV_DEPTH, lane)]
            S[_at(L, e + EV_DEPTH, lane)] = d if pos and d > mx else mx
            f = S[_at(L, e + EV_FIRST, lane)]
            S[_at(L, e + EV_FIRST, lane)] = float(k) if pos and f < 0.0 else f


@njit(cache=True, inline="always")
def _command_ok(cmd, S, L, lane):
    ok = True
    for j in range(3):
        ok = ok & (abs(cmd[j, lane]) <= S[_at(L, ROW_LIM + LIM_CMD + j, lane)])
    return ok


@njit(cache=True, inline="always")
def _any_command_breaks(cmd, S, L, live):
    """As :func:`_scan_state` for the commands cmd (3, L) and their bound."""
    bad = False
    for lane in range(L):
        bad = bad | ((live[lane] != 0.0) & (not _command_ok(cmd, S, L, lane)))
    return bad


@njit(cache=True, inline="always")
def _check_command(cmd, S, L, lane):
    """(joint, reason) of the command check the lane breaks by most (as :func:`_check_state`):
    reason 4 non-finite, 5 beyond its bound."""
    best, reason, top = -1, 0, 0.0
    for j in range(3):
        c = cmd[j, lane]
        b = S[_at(L, ROW_LIM + LIM_CMD + j, lane)]
        sc = _break_score(c, -b, b)
        if sc > top:
            best, reason, top = j, 5 if math.isfinite(c) else 4, sc
    return best, reason


@njit(cache=True, inline="always")
def _clip(a, lim):
    # saturation to ±lim; NaN stays NaN (the command checks flag it)
    return lim if a > lim else (-lim if a < -lim else a)


@njit(cache=True, inline="always")
def _stop(S, L, lane, status, i, k, j, reason):
    # flag rollout i, and park its lane at rest with zero input
    status[i, 0], status[i, 1], status[i, 2], status[i, 3] = k, 1, j + 1, reason
    for c in range(6):
        S[_at(L, ROW_X + c, lane)] = 0.0
    for c in range(3):
        S[_at(L, ROW_U + c, lane)] = 0.0


@njit(cache=True, inline="always")
def _run(L, law, P, first, count, p_model, gains, state, dt, substeps, ref, D, Dscale, noise,
         limits, delay, q0, qd0, nd, w0, out_metrics, status, out_events, rec, rec_diag):
    """Rollouts ``first … first+count−1`` (1 ≤ count ≤ L) in L lanes (see the module docstring).

    ========================  =================  ==============================================
    argument                  shape              meaning
    ========================  =================  ==============================================
    law                       LAW_TYPE           the compiled law (:mod:`cyltrack.control.abi`)
    P                         (N, P_SIZE)        every rollout's packed plant
    p_model, gains            (P_SIZE,), (n_g,)  the law's nominal model and gains (shared)
    state                     (L, n_s)           the lanes' law state, initialised by the caller
    dt, substeps              —                  control period (s), RK4 steps per period
    ref = (Qd, Qdd, Qddd)     (n+1, 3) each      the reference on the grid (shared)
    D, Dscale                 (N or 1, n+1, 3),  each rollout's disturbance (or one shared),
                              (N, 3)             multiplied per joint by its scale as applied
    noise = (Nq, Nqd)         (N or 0, n+1, 3)   measurement noise (0 rows: none)
    limits                    (N, NLIM)          every rollout's saturation (inf: none),
                                                 divergence bounds, joint limits, end stops
                                                 (the ``LIM_*`` layout)
    delay                     —                  delay in periods
    q0, qd0                   (3,), (3,)         initial state
    nd, w0                    —                  the law's diag width; first metric sample
    out_metrics               (N or 0, 9, 3)     saved metrics (0 rows: not saved; NaN for a
                                                 stopped rollout or < 2 samples)
    status                    (N, 4)             rows recorded, diverged, joint, reason
    out_events                (N, 3, 3)          per joint: first sample outside its limits
                                                 (−1: none), deepest excursion, samples
                                                 outside, over the rows recorded
    rec = (q, q̇, τ, τ_cmd)    (N or 0, n+1, 3)   saved trajectory (0 rows: not saved): true
                              each               state, applied and commanded torque
    rec_diag                  (N or 0, n+1, nd)  the law's diag per period
    ========================  =================  ==============================================

    (Tuples keep the argument count within 30: CPython 3.11 passes more through a tuple, which
    numba cannot inline.)
    """
    Qd, Qdd, Qddd = ref
    Nq, Nqd = noise
    rec_q, rec_qd, rec_tau, rec_cmd = rec
    n = Qd.shape[0] - 1
    shared_d = D.shape[0] == 1
    noisy = Nq.shape[0] > 0
    record = rec_q.shape[0] > 0
    metrics = out_metrics.shape[0] > 0
    S = np.zeros(NROWS * L)
    live = np.zeros(L)  # 1.0 while the lane runs, 0.0 once stopped (or spare)
    diag = np.zeros((nd, L))
    buf = np.zeros((delay + 1, 3, L))
    qm = np.empty((3, L))
    qdm = np.empty((3, L))
    cmd = np.zeros((3, L))
    rd = np.empty(3)
    rdd = np.empty(3)
    rddd = np.empty(3)
    src = np.empty(L, dtype=np.int64)  # the rollout each lane runs (spare lanes: the first)
    dsc = np.empty((3, L))
    for lane in range(L):
        src[lane] = first + lane if lane < count else first
        for j in range(3):
            dsc[j, lane] = Dscale[src[lane], j]
        for c in range(P_SIZE):
            S[_at(L, ROW_P + c, lane)] = P[src[lane], c]
        for c in range(NLIM):
            S[_at(L, ROW_LIM + c, lane)] = limits[src[lane], c]
        for j in range(3):
            S[_at(L, ROW_EV + 3 * j + EV_FIRST, lane)] = -1.0
        for j in range(3):
            S[_at(L, ROW_X + j, lane)] = q0[j]
            S[_at(L, ROW_X + 3 + j, lane)] = qd0[j]
        live[lane] = 1.0 if lane < count else 0.0
    for lane in range(count):
        status[first + lane, 0] = n + 1
        status[first + lane, 1] = 0
        status[first + lane, 2] = 0
        status[first + lane, 3] = 0
    coulomb = has_coulomb(S, L)
    stops = has_end_stops(S, L)
    h = dt / substeps
    nalive = count
    for k in range(n + 1):
        # 1. stop a lane whose true state is non-finite or beyond its bound; record the rest,
        # and their joint-limit events
        bad, outside = _scan_state(S, L, live)
        if bad:
            for lane in range(L):
                if live[lane] != 0.0 and not _state_ok(S, L, lane)[0]:
                    j, reason = _check_state(S, L, lane)
                    _stop(S, L, lane, status, first + lane, k, j, reason)
                    live[lane] = 0.0
                    nalive -= 1
        if nalive == 0:
            break
        if outside:
            _accumulate_events(S, L, live, k)
        if record:
            for lane in range(count):
                i = first + lane
                for j in range(3):
                    rec_q[i, k, j] = S[_at(L, ROW_X + j, lane)]
                    rec_qd[i, k, j] = S[_at(L, ROW_X + 3 + j, lane)]
        # the last sample repeats the last applied torque (ROW_T holds it, or 0): no law there
        last = k == n
        if not last:
            # 2. the law, once for every lane, on the measured states
            for j in range(3):
                for lane in range(L):
                    qm[j, lane] = S[_at(L, ROW_X + j, lane)]
                    qdm[j, lane] = S[_at(L, ROW_X + 3 + j, lane)]
            if noisy:
                for j in range(3):
                    for lane in range(L):
                        qm[j, lane] = qm[j, lane] + Nq[src[lane], k, j]
                        qdm[j, lane] = qdm[j, lane] + Nqd[src[lane], k, j]
            for j in range(3):
                rd[j] = Qd[k, j]
                rdd[j] = Qdd[k, j]
                rddd[j] = Qddd[k, j]
            law(k * dt, dt, qm, qdm, rd, rdd, rddd, gains, p_model, state, cmd, diag)
            if _any_command_breaks(cmd, S, L, live):
                for lane in range(L):
                    if live[lane] != 0.0 and not _command_ok(cmd, S, L, lane):
                        j, reason = _check_command(cmd, S, L, lane)
                        _stop(S, L, lane, status, first + lane, k, j, reason)
                        live[lane] = 0.0
                        nalive -= 1
            # 3. delay line, saturation, disturbance; a stopped lane gets zero input
            # without a delay the command is applied as it is: no store into the delay line and
            # load back
            if delay > 0:
                buf[k % (delay + 1)] = cmd
            held = buf[(k + 1) % (delay + 1)] if delay > 0 else cmd
            for j in range(3):
                rl = ROW_LIM + LIM_TAU + j
                if shared_d:  # one profile: no gather, so the lane loop vectorises
                    dk = D[0, k, j]
                    for lane in range(L):
                        a = _clip(held[j, lane], S[_at(L, rl, lane)])
                        S[_at(L, ROW_T + j, lane)] = a
                        S[_at(L, ROW_U + j, lane)] = (a + dk * dsc[j, lane] if live[lane] != 0.0
                                                      else 0.0)
                else:
                    for lane in range(L):
                        a = _clip(held[j, lane], S[_at(L, rl, lane)])
                        d = D[src[lane], k, j] * dsc[j, lane]
                        S[_at(L, ROW_T + j, lane)] = a
                        S[_at(L, ROW_U + j, lane)] = a + d if live[lane] != 0.0 else 0.0
        # sample k's applied and commanded torque and diag into the trajectory, its terms into
        # the metric sums. Written out here, not in an inlined function: an array passed into
        # one is reference-counted there each period, and a batch's threads share these
        # arrays' counters (atomic operations on one cache line)
        if record:
            for lane in range(count):
                i = first + lane
                for j in range(3):
                    rec_tau[i, k, j] = S[_at(L, ROW_T + j, lane)]
                    rec_cmd[i, k, j] = cmd[j, lane]
                for r in range(nd):
                    rec_diag[i, k, r] = diag[r, lane]
        if metrics and k >= w0:
            accumulate_metrics(S, L, (Qd[k, 0], Qd[k, 1], Qd[k, 2]), k, w0, dt)
        if last:
            break
        # 4. every lane's plant over the period (stopped lanes too: finite, and never read)
        rk4_lanes(S, L, h, substeps, coulomb, stops)
    for lane in range(count):
        for j in range(3):
            for c in range(3):
                out_events[first + lane, j, c] = S[_at(L, ROW_EV + 3 * j + c, lane)]
    if metrics:
        m = n + 1 - w0
        for lane in range(count):
            i = first + lane
            if live[lane] != 0.0 and m >= 2:
                finish_metrics(S, L, lane, (Qd[n, 0], Qd[n, 1], Qd[n, 2]), m, dt,
                               out_metrics[i])
            else:
                for r in range(out_metrics.shape[1]):
                    for j in range(3):
                        out_metrics[i, r, j] = np.nan


def _one(law, P, first, count, p_model, gains, state, dt, substeps, ref, D, Dscale, noise,
         limits, delay, q0, qd0, nd, w0, out_metrics, status, out_events, rec, rec_diag):
    _run(1, law, P, first, count, p_model, gains, state, dt, substeps, ref, D, Dscale, noise,
         limits, delay, q0, qd0, nd, w0, out_metrics, status, out_events, rec, rec_diag)


def _group(law, P, first, count, p_model, gains, state, dt, substeps, ref, D, Dscale, noise,
           limits, delay, q0, qd0, nd, w0, out_metrics, status, out_events, rec, rec_diag):
    _run(LANES, law, P, first, count, p_model, gains, state, dt, substeps, ref, D, Dscale, noise,
         limits, delay, q0, qd0, nd, w0, out_metrics, status, out_events, rec, rec_diag)


# the two instantiations of _run; dispatchers without a signature compile nothing at import
rollout_one = njit(cache=True, error_model="numpy")(_one)
rollout_group = njit(cache=True, error_model="numpy")(_group)


def _batch(law, P, p_model, gains, state0, dt, substeps, ref, D, Dscale, noise, limits, delay,
           q0, qd0, nd, w0, nblocks, out_metrics, status, out_events, rec, rec_diag):
    N = P.shape[0]
    groups = (N + LANES - 1) // LANES
    ns = state0.shape[0]
    # groups of LANES rollouts (the last one possibly ragged) in ``nblocks`` contiguous blocks
    for b in prange(nblocks):
        state = aligned_rows(LANES, ns)
        for g in range(b * groups // nblocks, (b + 1) * groups // nblocks):
            for lane in range(LANES):
                state[lane, :] = state0
            first = g * LANES
            rollout_group(law, P, first, min(LANES, N - first), p_model, gains, state, dt,
                          substeps, ref, D, Dscale, noise, limits, delay, q0, qd0, nd, w0,
                          out_metrics, status, out_events, rec, rec_diag)


batch_rollouts = njit(cache=True, error_model="numpy", parallel=True)(_batch)

_V = types.float64[::1]
_M = types.float64[:, ::1]
_M3 = types.float64[:, :, ::1]
_I = types.int64

#: the engine's signature (the law a first-class function value: compiled once for every law)
ENGINE_SIGNATURE = types.void(
    LAW_TYPE, _M, _I, _I, _V, _V, _M, types.float64, _I, types.UniTuple(_M, 3), _M3, _M,
    types.UniTuple(_M3, 2), _M, _I, _V, _V, _I, _I, _M3, types.int64[:, ::1], _M3,
    types.UniTuple(_M3, 4), _M3)
BATCH_SIGNATURE = types.void(
    LAW_TYPE, _M, _V, _V, _V, types.float64, _I, types.UniTuple(_M, 3), _M3, _M,
    types.UniTuple(_M3, 2), _M, _I, _V, _V, _I, _I, _I, _M3, types.int64[:, ::1], _M3,
    types.UniTuple(_M3, 4), _M3)


def compiled(dispatcher: Any) -> Any:
    """``dispatcher`` (:data:`rollout_one`, :data:`rollout_group` or :data:`batch_rollouts`)
    compiled to its signature on first use rather than at import (:func:`compiled_to`)."""
    return compiled_to(dispatcher,
                       BATCH_SIGNATURE if dispatcher is batch_rollouts else ENGINE_SIGNATURE)


#: what a run can keep
SAVE = ("trajectory", "metrics", "both")
