"""Sweep throughput: rollouts/s through ``cyltrack.sweep.run``, and Dask's overhead over local.

Run: ``python benchmarks/bench_sweep.py [--n 10000] [--duration 10] [--no-dask]``.
Scenario physical/sinusoid@1 (the physical sinusoid), its duration overridden (10 s at the
scenario's 1 kHz), ±20 % on masses and I3, per controller (ASMC-NN, SMC) on the local executor
(this process, every core through the batch engine), then the same sweep through a Dask
``LocalCluster`` of one worker process (one thread submitting chunks, numba using every core in
the worker) and the ratio of the two wall times (best of ``--repeat``). Each timing is preceded
by a 2-rollout warm-up on the same executor, so compilation and worker start-up are not
counted; the results of the two executors are checked to be identical. Also printed: the
sweep's per-rollout Python alone (``montecarlo.draw``: the rollout's seeds, its plant drawn and
validated), µs a rollout, this thread's CPU time, best of ``--repeat``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import pandas as pd

from cyltrack.scenarios import resolve
from cyltrack.sweep import run
from cyltrack.sweep.montecarlo import draw
from cyltrack.sweep.spec import parse


def best_of(repeat: int, fn: Callable[[], pd.DataFrame]) -> tuple[float, pd.DataFrame]:
    best = float("inf")
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        df = fn()
        best = min(best, time.perf_counter() - t0)
    return best, df


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000, help="rollouts per controller")
    ap.add_argument("--duration", type=float, default=10.0, help="rollout length, s")
    ap.add_argument("--chunk", type=int, default=500, help="rollouts per chunk")
    ap.add_argument("--controllers", default="asmc-nn,smc")
    ap.add_argument("--scenario", default="physical/sinusoid")
    ap.add_argument("--vary", default="mass=0.2,inertia=0.2",
                    help="the --vary spec, e.g. mass=0.2,onset=1:2 on physical/disturbance")
    ap.add_argument("--repeat", type=int, default=1,
                    help="time each sweep R times and keep the fastest (a shared machine)")
    ap.add_argument("--no-dask", action="store_true", help="skip the LocalCluster comparison")
    ap.add_argument("--dask-monitors", action="store_true",
                    help="keep the Dask worker's profiler and memory monitor at their defaults")
    a = ap.parse_args()
    kw = {"vary": a.vary, "seed": 0, "duration": a.duration, "chunk": a.chunk}
    names = [s.strip() for s in a.controllers.split(",")]
    print(f"{a.scenario}, {a.n} rollouts x {a.duration} s at 1 kHz, vary {a.vary}, "
          f"chunk {a.chunk}")
    local: dict[str, tuple[float, pd.DataFrame]] = {}
    for name in names:
        run(a.scenario, 2, controllers=[name], **{**kw, "chunk": 2})  # compile / load cache
        dt, df = best_of(a.repeat, lambda nm=name: run(a.scenario, a.n, controllers=[nm], **kw))
        local[name] = (dt, df)
        print(f"local  {name:8s} {dt:8.2f} s  {a.n / dt:9.1f} rollouts/s  "
              f"diverged {int(df.diverged.sum() // 3)}")
    spec, plant = parse(a.vary), resolve(a.scenario).plant
    per = float("inf")
    for _ in range(max(1, a.repeat)):
        t0 = time.thread_time()
        for i in range(a.n):
            draw(spec, plant, 0, i)
        per = min(per, (time.thread_time() - t0) / a.n)
    print(f"draws  {per * 1e6:.1f} us a rollout (seeds, plant drawn and validated), "
          f"{a.n * per:.2f} s of the sweep's time")
    if a.no_dask:
        return
    import os

    import dask
    from distributed import Client, LocalCluster

    # Dask's nanny sets OMP_NUM_THREADS=1 in its workers by default; numba's OpenMP threading
    # layer then runs the batch engine on one core. Give the worker every core, as local has.
    # On two cores the worker's own monitors (the statistical profiler every 10 ms, memory every
    # 100 ms) take their time from the compute; a throughput run turns them off (--dask-monitors
    # keeps Dask's defaults).
    cores = str(os.cpu_count() or 1)
    quiet = {} if a.dask_monitors else {
        "distributed.worker.profile.enabled": False,
        "distributed.worker.memory.monitor-interval": "5s",
        "distributed.admin.system-monitor.interval": "5s",
        "distributed.worker.memory.target": False, "distributed.worker.memory.spill": False,
        "distributed.worker.memory.pause": False, "distributed.worker.memory.terminate": False}
    with dask.config.set({"distributed.nanny.pre-spawn-environ.OMP_NUM_THREADS": cores,
                          **quiet}), \
            LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        for name in names:
            run(a.scenario, 2, controllers=[name], client=client, **{**kw, "chunk": 2})
            dt, df = best_of(a.repeat, lambda nm=name: run(a.scenario, a.n, controllers=[nm],
                                                          client=client, **kw))
            t_local, df_local = local[name]
            pd.testing.assert_frame_equal(df, df_local, check_exact=True)
            print(f"dask   {name:8s} {dt:8.2f} s  {a.n / dt:9.1f} rollouts/s  "
                  f"dask/local {dt / t_local:.3f} (overhead {100 * (dt / t_local - 1):+.1f} %)"
                  f"  identical to local")


if __name__ == "__main__":
    main()
