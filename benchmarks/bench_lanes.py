"""The engine's cost per lane and period for several lane counts, one group on one core.

Run: ``python benchmarks/bench_lanes.py [--lanes 32,64,128] [--laws smc,asmc-nn] [--repeat R]``.
The engine's source (``cyltrack.sim.engine._run``) is instantiated here for each lane count L,
as the package instantiates it for ``LANES`` (a batch's group) and 1 (a single rollout), and one
group of L rollouts of 5 s at 1 kHz (physical sinusoid, ±20 % masses) is timed; every variant is
run in turn, ``--repeat`` rounds, keeping each one's best, so the machine's load falls on all
alike. Also printed, for the package's ``LANES``: the same with the metrics not saved, and with
2 and 3 RK4 substeps, which split the cost into the law and loop, the metric sums, and one RK4
step of the plant. Name the CPU beside the figures. Times are this
thread's CPU time (``time.thread_time``): another process's load takes no time from them.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable

import numpy as np
from numba import njit

import cyltrack as ct
from cyltrack.sim import engine
from cyltrack.sim.engine import ENGINE_SIGNATURE, LANES, _run, aligned_rows, compiled
from cyltrack.sim.simulate import prepare

REF = ct.reference.Sinusoid(amplitude=(math.pi / 6, 0.15, 0.15), frequency=1.0,
                            offset=(0.0, 0.375, 0.6))
T = 5.0


def group_engine(L: int) -> Callable[..., None]:
    """``_run`` for L lanes (L a compile-time constant, as in the package's instantiations)."""
    if L == LANES:
        return compiled(engine.rollout_group)  # type: ignore[no-any-return]

    def group(law, P, first, count, p_model, gains, state, dt, substeps, ref, D, Dscale,  # type: ignore[no-untyped-def]
              noise, limits, delay, q0, qd0, nd, w0, out_metrics, status, events, rec,
              rec_diag):
        _run(L, law, P, first, count, p_model, gains, state, dt, substeps, ref, D, Dscale,
             noise, limits, delay, q0, qd0, nd, w0, out_metrics, status, events, rec,
             rec_diag)

    return njit(ENGINE_SIGNATURE, error_model="numpy")(group)  # type: ignore[no-any-return]


def runner(L: int, law: str, substeps: int, metrics: bool) -> Callable[[], None]:
    arm = ct.CylindricalArm()
    rng = np.random.default_rng(0)
    P = np.stack([arm.perturbed(rng, 0.2).pack() for _ in range(L)])
    ctrl = ct.control.make(law)
    prep = prepare(arm, ctrl, REF, T, substeps=substeps)
    n1 = prep.t.shape[0]
    state0 = np.ascontiguousarray(ctrl.initial_state(arm.params, prep.dt))
    nd = len(ctrl.diag_names)
    out = np.empty((L if metrics else 0, 9, 3))
    status = np.empty((L, 4), dtype=np.int64)
    events = np.zeros((L, 3, 3))
    limits = np.stack([prep.limits] * L)
    noise = (np.zeros((0, n1, 3)),) * 2
    rec = (np.zeros((0, n1, 3)),) * 4
    rec_diag = np.zeros((0, n1, nd))
    eng = group_engine(L)
    fn, gains, p_model = ctrl.law, ctrl.law_gains(), arm.pack().copy()

    def run() -> None:
        state = aligned_rows(L, state0.shape[0])  # as a batch allocates it
        state[:] = state0
        eng(fn, P, 0, L, p_model, gains, state, prep.dt, prep.substeps,
            (prep.Qd, prep.Qdd, prep.Qddd), np.ascontiguousarray(prep.D[None]), np.ones((L, 3)),
            noise, limits, prep.delay, prep.q0, prep.qd0, nd, 0, out, status, events, rec,
            rec_diag)

    run()  # compiles, or loads from the cache
    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lanes", default="32,64,128")
    ap.add_argument("--laws", default="smc,asmc-nn")
    ap.add_argument("--repeat", type=int, default=7)
    a = ap.parse_args()
    periods = round(T / 1e-3)
    cases: dict[str, tuple[int, Callable[[], None]]] = {}
    for law in a.laws.split(","):
        for L in (int(x) for x in a.lanes.split(",")):
            mark = " (LANES)" if L == LANES else ""
            cases[f"{law:8s} L = {L:3d}{mark}"] = (L, runner(L, law, 1, True))
        cases[f"{law:8s} L = {LANES:3d}, metrics not saved"] = (LANES, runner(LANES, law, 1, False))
        for sub in (2, 3):
            cases[f"{law:8s} L = {LANES:3d}, {sub} RK4 substeps"] = (LANES,
                                                                   runner(LANES, law, sub, True))
    best = dict.fromkeys(cases, math.inf)
    for _ in range(a.repeat):
        for name, (_, run) in cases.items():
            t0 = time.thread_time()
            run()
            best[name] = min(best[name], time.thread_time() - t0)
    for name, (L, _) in cases.items():
        print(f"{name:40s} {best[name] / L / periods * 1e9:7.1f} ns per lane and period")


if __name__ == "__main__":
    main()
