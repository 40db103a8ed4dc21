"""Lanes of rollouts: ``LANES`` closed loops advanced in lockstep, the plants integrated together.

A batch spends most of a rollout in the RK4 integration of the plant, a serial chain of divisions
(``accel_s`` four times per step). Here ``LANES`` rollouts share one pass through the control
periods: per period the law runs once for all lanes (the lane ABI of
:mod:`cyltrack.control.abi`), the checks, delay line and saturation are passes over lanes, then
the ``LANES`` plants are integrated by one loop over lanes whose body is one RK4 step of one lane,
which LLVM vectorises across lanes (struct of arrays: each state component is a row of length
``LANES``).

Bit-identical to :func:`cyltrack.sim.kernel.rollout_core`: every lane performs the same IEEE-754
double operations in the same order as ``_rk4``/``accel_s`` (vector ``add``/``mul``/``div`` round
each element exactly as their scalar forms do; numba compiles without fast-math, so LLVM neither
reassociates nor contracts ``a * b + c`` into an FMA; checked in the generated code: the lane
loop becomes 8-wide ``vdivpd``/``vmulpd`` on zmm registers and holds no FMA). The integration is
compiled with numba's ``error_model="numpy"``: the default model puts a ZeroDivisionError branch on
every division, which keeps LLVM from vectorising; the divisors here (m11 ≥ J0 > 0, m_z, m33 > 0,
and the constant 6) are never zero, so no result changes. The loop semantics are those of
``rollout_core``: same divergence checks in the same order (a branch-free pass over lanes finds
the suspects, then each suspect's joint and reason are found as rollout_core finds them), the
same delay line, saturation, measurement noise, disturbance and zero-order-hold rule for the last
sample. A lane that diverges
is flagged with its own period, joint and reason, and idles (its plant is parked at rest and gets
zero input so its arithmetic stays finite; the law still computes it and its sums are discarded)
while the other lanes continue. A
group of fewer than ``LANES`` rollouts (the ragged end of a batch) pads the spare lanes with idle
copies of its first plant.

No trajectory is stored: the batch metrics of each lane are summed as the run goes
(:func:`accumulate_metrics`), term for term and in the order of ``batch.core_metrics``.

Layout: a lane bank ``S`` is one flat array of ``NROWS`` rows of ``LANES`` (row r, lane l
at r·LANES + l): the packed plant parameters of each lane (rows ``ROW_P`` + the ``P_*`` indices of
:mod:`cyltrack.model.params`), its state θ1, q2, q3, θ̇1, q̇2, q̇3 (rows ``ROW_X`` …), its held
input u1, u2, u3 (rows ``ROW_U`` …), its applied torque (rows ``ROW_T`` …) and its metric sums
(rows ``ROW_ACC`` …). One array with rows a constant ``LANES`` apart lets LLVM prove the rows
disjoint, so the lane loops vectorise without run-time alias checks.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from cyltrack.model.params import (
    P_C3,
    P_COUL,
    P_G,
    P_J0,
    P_M2,
    P_M3,
    P_MP,
    P_SIZE,
    P_VC,
    P_VISC,
)

#: rollouts advanced together. LLVM vectorises a loop of unknown length (a law's loop over its
#: lanes) 8 wide and 4 deep, 32 per pass with AVX-512, and does a shorter one element by element:
#: 32 lanes let every law's lane loop and the integration run as vectors (``python
#: benchmarks/bench_sim.py --batch 2000`` with this set to 8, then 32, on the 2-core machine: SMC
#: 3,972 and 9,705 rollouts/s, ASMC-NN 689 and 755). A group's bank is ~17 KB.
LANES = 32


#: bytes of a cache line: :func:`aligned_rows` starts a law's state on one
CACHE_LINE = 64


@njit(cache=True)
def aligned_rows(rows, cols):
    """An uninitialised (rows, cols) C-contiguous float64 array whose data starts on a
    :data:`CACHE_LINE` boundary (and so does every row when cols is a multiple of 8).

    For a law's state: a 512-bit vector load that straddles two cache lines costs about two, and
    numpy and numba align arrays to 16 or 32 bytes only, so a network's passes over its centres
    ran ~15 % slower on half the allocations (``python benchmarks/bench_network.py`` on the
    2-core machine: 117-124 ns a lane on a cache line, 139-147 ns 32 bytes off).
    """
    buf = np.empty(rows * cols + CACHE_LINE // 8)
    k = ((-buf.ctypes.data) % CACHE_LINE) // 8
    return buf[k:k + rows * cols].reshape((rows, cols))


#: rows of a lane bank ``S`` (NROWS, LANES), flattened row-major: plant parameters (the ``P_*``
#: layout), then the state θ1, q2, q3, θ̇1, q̇2, q̇3, then the held input u1, u2, u3 (applied
#: torque plus disturbance), then the applied torque τ1, τ2, τ3 (what the metrics see), then
#: the running sums of the batch metrics: for joint j, row ROW_ACC + j·ACC_N + ACC_*
ROW_P = 0
ROW_X = ROW_P + P_SIZE
ROW_U = ROW_X + 6
ROW_T = ROW_U + 3
ROW_ACC = ROW_T + 3
ACC_SE, ACC_ST2, ACC_MX, ACC_PK, ACC_IA, ACC_ISQ, ACC_ITA, ACC_EN, ACC_TV = range(9)
ACC_A, ACC_E2, ACC_TA, ACC_U2, ACC_U = range(9, 14)  # the previous sample's terms
ACC_N = 14
NROWS = ROW_ACC + 3 * ACC_N


def bank(P: np.ndarray, X: np.ndarray, U: np.ndarray) -> np.ndarray:
    """The flat lane bank of packed plants ``P`` (LANES, P_SIZE), states ``X`` (LANES, 6) and
    inputs ``U`` (LANES, 3): row r of the stacked transposes at r·LANES … r·LANES + LANES − 1."""
    shapes = {"P": (P, P_SIZE), "X": (X, 6), "U": (U, 3)}
    for name, (a, w) in shapes.items():
        if np.shape(a) != (LANES, w):
            raise ValueError(f"{name}: expected shape ({LANES}, {w}), got {np.shape(a)}")
    return np.ascontiguousarray(np.concatenate([np.asarray(P, dtype=np.float64).T,
                                                np.asarray(X, dtype=np.float64).T,
                                                np.asarray(U, dtype=np.float64).T]).ravel())


@njit(cache=True, inline="always")
def _at(row: int, lane: int) -> int:
    # one flat array with rows a constant LANES apart: LLVM proves the rows disjoint and
    # vectorises without run-time alias checks (separate arrays need too many of them)
    return row * LANES + lane


@njit(cache=True, inline="always", error_model="numpy")
def accel_lane(S: np.ndarray, lane: int, q3: float, v1: float, v2: float, v3: float, u1: float,
               u2: float, u3: float, coulomb: bool) -> tuple[float, float, float]:
    """q̈ of one lane: ``accel_s`` with the parameters read from that lane of the bank ``S``.

    The same formulas in the same order as :func:`cyltrack.model.dynamics.accel_s`
    (PAPER_NOTES §2): with r = q3 − c3 and h = m3 r + m_p q3,
    m11 = J0 + m3 r² + m_p q3², m_z = m2 + m3 + m_p, m33 = m3 + m_p, G2 = m_z g,
    c1 = h (q̇3 q̇1 + q̇1 q̇3), c3 = −h q̇1 q̇1, F_i = b_i q̇_i [+ f_c,i tanh(q̇_i / v_c) if f_c,i ≠ 0],
    q̈1 = (u1 − c1 − F1)/m11, q̈2 = (u2 − G2 − F2)/m_z, q̈3 = (u3 − c3 − F3)/m33.

    ``coulomb`` False skips the Coulomb terms (exact when every f_c of the lane is zero, as
    ``accel_s`` skips them itself); it keeps the lane loop free of calls and branches so that it
    vectorises.
    """
    m3 = S[_at(ROW_P + P_M3, lane)]
    c3 = S[_at(ROW_P + P_C3, lane)]
    mp = S[_at(ROW_P + P_MP, lane)]
    r = q3 - c3
    m11 = S[_at(ROW_P + P_J0, lane)] + m3 * r * r + mp * q3 * q3
    mz = S[_at(ROW_P + P_M2, lane)] + m3 + mp
    m33 = m3 + mp
    h = m3 * (q3 - c3) + mp * q3
    cor1 = h * (v3 * v1 + v1 * v3)
    cor3 = -h * v1 * v1
    f1 = S[_at(ROW_P + P_VISC, lane)] * v1
    f2 = S[_at(ROW_P + P_VISC + 1, lane)] * v2
    f3 = S[_at(ROW_P + P_VISC + 2, lane)] * v3
    if coulomb:
        vc = S[_at(ROW_P + P_VC, lane)]
        fc1 = S[_at(ROW_P + P_COUL, lane)]
        fc2 = S[_at(ROW_P + P_COUL + 1, lane)]
        fc3 = S[_at(ROW_P + P_COUL + 2, lane)]
        if fc1 != 0.0:
            f1 += fc1 * math.tanh(v1 / vc)
        if fc2 != 0.0:
            f2 += fc2 * math.tanh(v2 / vc)
        if fc3 != 0.0:
            f3 += fc3 * math.tanh(v3 / vc)
    a1 = (u1 - cor1 - f1) / m11
    a2 = (u2 - mz * S[_at(ROW_P + P_G, lane)] - f2) / mz
    a3 = (u3 - cor3 - f3) / m33
    return a1, a2, a3


@njit(cache=True)
def has_coulomb(S: np.ndarray) -> bool:
    """Whether any lane of the bank has a non-zero Coulomb friction level (then tanh is used)."""
    for lane in range(LANES):
        for j in range(3):
            if S[_at(ROW_P + P_COUL + j, lane)] != 0.0:
                return True
    return False


@njit(cache=True, error_model="numpy")
def accel_lanes(S: np.ndarray, out: np.ndarray) -> None:
    """out (3, LANES) ← q̈ of every lane of the bank at its state under its input."""
    coulomb = has_coulomb(S)
    for lane in range(LANES):
        out[0, lane], out[1, lane], out[2, lane] = accel_lane(
            S, lane, S[_at(ROW_X + 2, lane)], S[_at(ROW_X + 3, lane)], S[_at(ROW_X + 4, lane)],
            S[_at(ROW_X + 5, lane)], S[_at(ROW_U, lane)], S[_at(ROW_U + 1, lane)],
            S[_at(ROW_U + 2, lane)], coulomb)


@njit(cache=True, inline="always", error_model="numpy")
def _rk4_step_lane(S, lane, h, coulomb):
    # one step of kernel._rk4 for lane, written out the same way (operation for operation)
    u1, u2, u3 = S[_at(ROW_U, lane)], S[_at(ROW_U + 1, lane)], S[_at(ROW_U + 2, lane)]
    x1, x2, x3 = S[_at(ROW_X, lane)], S[_at(ROW_X + 1, lane)], S[_at(ROW_X + 2, lane)]
    v1, v2, v3 = S[_at(ROW_X + 3, lane)], S[_at(ROW_X + 4, lane)], S[_at(ROW_X + 5, lane)]
    hh = 0.5 * h
    a1, a2, a3 = accel_lane(S, lane, x3, v1, v2, v3, u1, u2, u3, coulomb)
    b1, b2, b3 = v1 + hh * a1, v2 + hh * a2, v3 + hh * a3
    c1, c2, c3 = accel_lane(S, lane, x3 + hh * v3, b1, b2, b3, u1, u2, u3, coulomb)
    d1, d2, d3 = v1 + hh * c1, v2 + hh * c2, v3 + hh * c3
    e1, e2, e3 = accel_lane(S, lane, x3 + hh * b3, d1, d2, d3, u1, u2, u3, coulomb)
    f1, f2, f3 = v1 + h * e1, v2 + h * e2, v3 + h * e3
    g1, g2, g3 = accel_lane(S, lane, x3 + h * d3, f1, f2, f3, u1, u2, u3, coulomb)
    S[_at(ROW_X, lane)] = x1 + h / 6.0 * (v1 + 2.0 * b1 + 2.0 * d1 + f1)
    S[_at(ROW_X + 1, lane)] = x2 + h / 6.0 * (v2 + 2.0 * b2 + 2.0 * d2 + f2)
    S[_at(ROW_X + 2, lane)] = x3 + h / 6.0 * (v3 + 2.0 * b3 + 2.0 * d3 + f3)
    S[_at(ROW_X + 3, lane)] = v1 + h / 6.0 * (a1 + 2.0 * c1 + 2.0 * e1 + g1)
    S[_at(ROW_X + 4, lane)] = v2 + h / 6.0 * (a2 + 2.0 * c2 + 2.0 * e2 + g2)
    S[_at(ROW_X + 5, lane)] = v3 + h / 6.0 * (a3 + 2.0 * c3 + 2.0 * e3 + g3)


@njit(cache=True, error_model="numpy")
def rk4_lanes(S: np.ndarray, h: float, n: int, coulomb: bool) -> None:
    """``n`` classical RK4 steps of length h for every lane of the bank, input held (in place).

    Every lane ends with exactly the state ``kernel._rk4`` gives for its plant, state and input.
    """
    for _ in range(n):
        if coulomb:
            for lane in range(LANES):
                _rk4_step_lane(S, lane, h, True)
        else:
            # no calls, no branches: this loop is the one LLVM vectorises across lanes
            for lane in range(LANES):
                _rk4_step_lane(S, lane, h, False)


@njit(cache=True, error_model="numpy")
def accumulate_metrics(S: np.ndarray, Qd: np.ndarray, k: int, w0: int, dt: float) -> None:
    """Add sample k (k ≥ w0) of every lane of the bank to its metric sums (rows ROW_ACC …).

    The terms and their order are those of ``cyltrack.sim.batch.core_metrics`` for one k, so the
    sums equal its sums over k = w0 … N−1 bit for bit: e = q_d − q, a = |e|, u = τ;
    se += e², st2 += u², max |e|, max |u|, and for k > w0 the trapezoids
    ½dt (a + a⁻), ½dt (e² + e⁻²), ½dt (t a + (t a)⁻) with t = (k − w0) dt, ½dt (u² + u⁻²), and
    the total variation |u − u⁻| (⁻: the previous sample).
    """
    later = k > w0
    for j in range(3):
        b = ROW_ACC + j * ACC_N
        qdj = Qd[k, j]
        for lane in range(LANES):
            e = qdj - S[_at(ROW_X + j, lane)]
            a = abs(e)
            u = S[_at(ROW_T + j, lane)]
            S[_at(b + ACC_SE, lane)] += e * e
            S[_at(b + ACC_ST2, lane)] += u * u
            mx = S[_at(b + ACC_MX, lane)]
            S[_at(b + ACC_MX, lane)] = a if a > mx else mx
            pk = S[_at(b + ACC_PK, lane)]
            S[_at(b + ACC_PK, lane)] = abs(u) if abs(u) > pk else pk
            ta = (k - w0) * dt * a
            if later:
                S[_at(b + ACC_IA, lane)] += 0.5 * dt * (a + S[_at(b + ACC_A, lane)])
                S[_at(b + ACC_ISQ, lane)] += 0.5 * dt * (e * e + S[_at(b + ACC_E2, lane)])
                S[_at(b + ACC_ITA, lane)] += 0.5 * dt * (ta + S[_at(b + ACC_TA, lane)])
                S[_at(b + ACC_EN, lane)] += 0.5 * dt * (u * u + S[_at(b + ACC_U2, lane)])
                S[_at(b + ACC_TV, lane)] += abs(u - S[_at(b + ACC_U, lane)])
            S[_at(b + ACC_A, lane)] = a
            S[_at(b + ACC_E2, lane)] = e * e
            S[_at(b + ACC_TA, lane)] = ta
            S[_at(b + ACC_U2, lane)] = u * u
            S[_at(b + ACC_U, lane)] = u


@njit(cache=True)
def finish_metrics(S: np.ndarray, lane: int, m: int, dt: float, out: np.ndarray) -> None:
    """out (9, 3) ← the batch metrics of one lane from its sums over m samples (core_metrics)."""
    dur = (m - 1) * dt
    for j in range(3):
        b = ROW_ACC + j * ACC_N
        out[0, j] = math.sqrt(S[_at(b + ACC_SE, lane)] / m)
        out[1, j] = S[_at(b + ACC_MX, lane)]
        out[2, j] = S[_at(b + ACC_IA, lane)]
        out[3, j] = S[_at(b + ACC_ISQ, lane)]
        out[4, j] = S[_at(b + ACC_ITA, lane)]
        out[5, j] = S[_at(b + ACC_EN, lane)]
        out[6, j] = math.sqrt(S[_at(b + ACC_ST2, lane)] / m)
        out[7, j] = S[_at(b + ACC_PK, lane)]
        out[8, j] = S[_at(b + ACC_TV, lane)] / dur if dur > 0 else 0.0


@njit(cache=True, inline="always")
def _stop(status, i, k, j, reason, S, lane):
    # flag rollout i as rollout_core does, and park its lane at rest with zero input
    status[i, 0], status[i, 1], status[i, 2], status[i, 3] = k, 1, j + 1, reason
    for c in range(6):
        S[_at(ROW_X + c, lane)] = 0.0
    for c in range(3):
        S[_at(ROW_U + c, lane)] = 0.0


@njit(cache=True, inline="always")
def _finite_within(x, bound):
    # |x| ≤ bound and x finite, without a branch (x − x is 0 exactly when x is finite)
    return (abs(x) <= bound) & (x - x == 0.0)


@njit(cache=True, inline="always")
def _count(flag):
    n = 0
    for lane in range(LANES):
        n += flag[lane]
    return n


@njit(cache=True, error_model="numpy")
def _state_suspect(S, alive, bounds, flag):
    """flag[lane] ← 1 where an alive lane's state breaks a check of ``rollout_core`` (any order);
    returns how many. A branch-free pass over lanes: the exact joint and reason of a flagged lane
    are found afterwards by :func:`_check_state`, in rollout_core's order."""
    for lane in range(LANES):
        ok = True
        for j in range(3):
            ok = ok & _finite_within(S[_at(ROW_X + j, lane)], bounds[j])
            ok = ok & _finite_within(S[_at(ROW_X + 3 + j, lane)], bounds[3 + j])
        flag[lane] = alive[lane] & (not ok)
    return _count(flag)


@njit(cache=True)
def _check_state(S, lane, bounds):
    """(joint, reason) of the first state check of ``rollout_core`` that lane breaks, or (−1, 0)."""
    for j in range(3):
        qj = S[_at(ROW_X + j, lane)]
        vj = S[_at(ROW_X + 3 + j, lane)]
        if not (math.isfinite(qj) and math.isfinite(vj)):
            return j, 1
        if abs(qj) > bounds[j]:
            return j, 2
        if abs(vj) > bounds[3 + j]:
            return j, 3
    return -1, 0


@njit(cache=True, error_model="numpy")
def _command_suspect(cmd, alive, bounds, flag):
    """As :func:`_state_suspect` for the commands cmd (3, LANES)."""
    for lane in range(LANES):
        ok = True
        for j in range(3):
            ok = ok & _finite_within(cmd[j, lane], bounds[6 + j])
        flag[lane] = alive[lane] & (not ok)
    return _count(flag)


@njit(cache=True)
def _check_command(cmd, lane, bounds):
    """(joint, reason) of the first command check of ``rollout_core`` that lane breaks."""
    for j in range(3):
        if not math.isfinite(cmd[j, lane]):
            return j, 4
        if abs(cmd[j, lane]) > bounds[6 + j]:
            return j, 5
    return -1, 0


@njit(cache=True, inline="always")
def _stop_flagged(check, data, bounds, flag, status, first, k, S, alive):
    """Stop every flagged lane with the joint and reason ``check(data, lane, bounds)`` finds
    (:func:`_check_state` or :func:`_check_command`); returns how many were stopped."""
    stopped = 0
    for lane in range(LANES):
        if flag[lane]:
            j, reason = check(data, lane, bounds)
            _stop(status, first + lane, k, j, reason, S, lane)
            alive[lane] = False
            stopped += 1
    return stopped


@njit(cache=True)
def rollout_lanes(law, P, first, count, p_model, gains, state0, dt, substeps, Qd, Qdd,
                  Qddd, D, Dscale, Nq, Nqd, tau_limit, delay, q0, qd0, bounds, nd, w0,
                  out_metrics, status):
    """Rollouts ``first … first+count−1`` (1 ≤ count ≤ LANES) of a batch in lockstep.

    Arguments as :func:`cyltrack.sim.kernel.rollout_core`, except: ``P`` (N, P_SIZE) the packed
    plants of the whole batch; ``state0`` (n_s,) one lane's initial law state; ``D`` (N or 1,
    n+1, 3) one disturbance per rollout or one shared, multiplied per joint by ``Dscale`` (N, 3)
    as it is applied (one product, as ``D · scale`` formed outside would be); ``Nq``, ``Nqd``
    (N or 0, n+1, 3)
    per-rollout measurement noise (0 rows: none); ``nd`` the law's diagnostics width. The law is
    called once per period for all ``LANES`` lanes (the lane ABI of :mod:`cyltrack.control.abi`);
    the checks, the delay line, saturation and disturbance are passes over lanes. Nothing is
    recorded: ``out_metrics`` (N, 9, 3) receives in row first+l the batch metrics of lane l over
    samples w0 … n, accumulated as the run goes (:func:`accumulate_metrics`; NaN if the lane
    diverged or fewer than 2 samples are left), and ``status`` (N, 4) in row first+l what
    ``rollout_core`` writes into its ``status``.
    """
    n = Qd.shape[0] - 1
    shared_d = D.shape[0] == 1
    noisy = Nq.shape[0] > 0
    S = np.zeros(NROWS * LANES)
    alive = np.zeros(LANES, dtype=np.bool_)
    flag = np.zeros(LANES, dtype=np.bool_)
    ns = state0.shape[0]
    state = aligned_rows(LANES, ns)
    diag = np.zeros((nd, LANES))
    buf = np.zeros((delay + 1, 3, LANES))
    qm = np.empty((3, LANES))
    qdm = np.empty((3, LANES))
    cmd = np.empty((3, LANES))
    rd = np.empty(3)
    rdd = np.empty(3)
    rddd = np.empty(3)
    src = np.empty(LANES, dtype=np.int64)  # the batch row of each lane's disturbance and noise
    dsc = np.empty((3, LANES))
    for lane in range(LANES):
        # spare lanes (lane ≥ count) idle on a copy of the group's first rollout
        src[lane] = first + lane if lane < count else first
        for j in range(3):
            dsc[j, lane] = Dscale[src[lane], j]
        for c in range(P_SIZE):
            S[_at(ROW_P + c, lane)] = P[src[lane], c]
        for j in range(3):
            S[_at(ROW_X + j, lane)] = q0[j]
            S[_at(ROW_X + 3 + j, lane)] = qd0[j]
        state[lane, :] = state0
        alive[lane] = lane < count
    for lane in range(count):
        status[first + lane, 0] = n + 1
        status[first + lane, 1] = 0
        status[first + lane, 2] = 0
        status[first + lane, 3] = 0
    coulomb = has_coulomb(S)
    h = dt / substeps
    nalive = count
    for k in range(n + 1):
        # 1. stop a lane whose true state is non-finite or beyond its bound
        if _state_suspect(S, alive, bounds, flag) > 0:
            nalive -= _stop_flagged(_check_state, S, bounds, flag, status, first, k, S, alive)
        if nalive == 0:
            break
        if k == n:  # the last sample repeats the last applied torque (ROW_T holds it, or 0)
            if k >= w0:
                accumulate_metrics(S, Qd, k, w0, dt)
            break
        # 2. the law, once for every lane, on the measured states
        for j in range(3):
            for lane in range(LANES):
                qm[j, lane] = S[_at(ROW_X + j, lane)]
                qdm[j, lane] = S[_at(ROW_X + 3 + j, lane)]
        if noisy:
            for j in range(3):
                for lane in range(LANES):
                    qm[j, lane] = qm[j, lane] + Nq[src[lane], k, j]
                    qdm[j, lane] = qdm[j, lane] + Nqd[src[lane], k, j]
        for j in range(3):
            rd[j] = Qd[k, j]
            rdd[j] = Qdd[k, j]
            rddd[j] = Qddd[k, j]
        law(k * dt, dt, qm, qdm, rd, rdd, rddd, gains, p_model, state, cmd, diag)
        if _command_suspect(cmd, alive, bounds, flag) > 0:
            nalive -= _stop_flagged(_check_command, cmd, bounds, flag, status, first, k, S, alive)
        # 3. delay line, saturation, disturbance; a stopped lane gets zero input
        slot = k % (delay + 1)
        old = (k + 1) % (delay + 1)
        for j in range(3):
            lim = tau_limit[j]
            for lane in range(LANES):
                buf[slot, j, lane] = cmd[j, lane]
            for lane in range(LANES):
                a = buf[old, j, lane]
                if a > lim:
                    a = lim
                elif a < -lim:
                    a = -lim
                d = (D[0, k, j] if shared_d else D[src[lane], k, j]) * dsc[j, lane]
                S[_at(ROW_T + j, lane)] = a
                S[_at(ROW_U + j, lane)] = a + d if alive[lane] else 0.0
        if k >= w0:
            accumulate_metrics(S, Qd, k, w0, dt)
        # 4. every lane's plant over the period (stopped lanes too: finite, and never read)
        rk4_lanes(S, h, substeps, coulomb)
    m = n + 1 - w0
    for lane in range(count):
        i = first + lane
        if alive[lane] and m >= 2:
            finish_metrics(S, lane, m, dt, out_metrics[i])
        else:
            for r in range(out_metrics.shape[1]):
                for j in range(3):
                    out_metrics[i, r, j] = np.nan
