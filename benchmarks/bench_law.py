"""Control-law cost per rollout and per period: one call for L lanes against one call per lane.

Run: ``python benchmarks/bench_law.py [--laws smc,asmc-nn,...] [--periods N]``. Each law is
called through its compiled entry point (the lane ABI of ``cyltrack.control.abi``) from a
compiled loop, on a fixed state near the physical workspace, ``--periods`` times:

- "L = 1" is one call per rollout, what the batch did before the lane ABI (the reference);
- "L = 32" is one call for a group of ``cyltrack.sim.engine.LANES`` rollouts, what it does now.

Printed: ns per lane per call for both and their ratio. Then the exponential the RBF network
uses, ``exp_neg``, against numpy's ``exp``: the largest relative error on [0, 700] and the time
of a vectorised pass over ``padded(50)`` = 64 values (the stored centre count of the default
network; 256-bit vectors, LLVM's choice for a plain loop on this machine) against a
loop calling the C library's ``exp``. Ratios are what to compare across machines. Times are
this thread's CPU time (``time.thread_time``), not wall time: on a shared machine another
process's load then takes no time from the figures (it still shares the caches).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from numba import njit, types

import cyltrack as ct
from cyltrack.control.abi import LAW_TYPE
from cyltrack.control.rbf import exp_neg, padded
from cyltrack.sim.engine import LANES, aligned_rows

_V = types.float64[::1]


@njit(types.float64(LAW_TYPE, types.int64, types.int64, _V, _V, _V))
def _calls(law, lanes, periods, gains, model, state0):  # type: ignore[no-untyped-def]
    q = np.empty((3, lanes))
    qd = np.zeros((3, lanes))
    for lane in range(lanes):
        q[0, lane], q[1, lane], q[2, lane] = 0.1, 0.375, 0.6
    q_d = np.array([0.12, 0.38, 0.61])
    qd_d = np.zeros(3)
    qdd_d = np.zeros(3)
    tau = np.zeros((3, lanes))
    diag = np.zeros((8, lanes))
    state = aligned_rows(lanes, state0.shape[0])  # as the batch engine allocates it
    for lane in range(lanes):
        state[lane, :] = state0
    acc = 0.0
    for k in range(periods):
        law(k * 1e-3, 1e-3, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau, diag)
        acc += tau[1, 0]
    return acc


@njit(fastmath={"contract", "reassoc"})
def _exp_neg_pass(y, out, reps):  # type: ignore[no-untyped-def]
    for _ in range(reps):
        for i in range(y.shape[0]):
            out[i] = exp_neg(y[i])


@njit
def _libm_pass(y, out, reps):  # type: ignore[no-untyped-def]
    for _ in range(reps):
        for i in range(y.shape[0]):
            out[i] = math.exp(-y[i])


def per_lane_ns(ctrl: ct.control.Controller, lanes: int, periods: int) -> float:
    arm = ct.CylindricalArm()
    state0 = np.ascontiguousarray(ctrl.initial_state(arm.params, 1e-3), dtype=np.float64)
    args = (ctrl.law_gains(), arm.pack().copy(), state0)
    _calls(ctrl.law, lanes, 10, *args)
    n = max(1, periods // lanes)
    best = math.inf
    for _ in range(3):
        t0 = time.thread_time()
        _calls(ctrl.law, lanes, n, *args)
        best = min(best, time.thread_time() - t0)
    return best / n / lanes * 1e9


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--laws", default="smc,asmc-nn,ctc,pid,stsmc,fsmc")
    ap.add_argument("--periods", type=int, default=640_000,
                    help="lane-periods per timing (the NN law is ~100x dearer: scaled down)")
    a = ap.parse_args()
    print(f"{'law':10s} {'L = 1 ns/lane':>14s} {f'L = {LANES} ns/lane':>15s} {'ratio':>7s}")
    for name in (s.strip() for s in a.laws.split(",")):
        ctrl = ct.control.make(name)
        periods = a.periods // 20 if name.startswith("asmc-nn") else a.periods
        one, many = per_lane_ns(ctrl, 1, periods), per_lane_ns(ctrl, LANES, periods)
        print(f"{name:10s} {one:14.1f} {many:15.1f} {one / many:7.2f}")
    ys = np.linspace(0.0, 700.0, 700_001)
    got = np.empty_like(ys)
    _exp_neg_pass(ys, got, 1)
    rel = np.max(np.abs(got - np.exp(-ys)) / np.exp(-ys))
    m = padded(int(ct.control.make("asmc-nn").gains.n_centres))  # type: ignore[attr-defined]
    y = np.random.default_rng(0).uniform(0.0, 3.0, m)
    out = np.empty(m)
    times = []
    for fn in (_exp_neg_pass, _libm_pass):
        fn(y, out, 10)
        t0 = time.thread_time()
        fn(y, out, 200_000)
        times.append((time.thread_time() - t0) / 200_000 * 1e9)
    print(f"exp_neg: max relative error on [0, 700] {rel:.2e}; {m} values {times[0]:.1f} ns, "
          f"C library exp {times[1]:.1f} ns, ratio {times[1] / times[0]:.2f}")


if __name__ == "__main__":
    main()
