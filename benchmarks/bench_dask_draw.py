"""A sweep's per-rollout Python inside a Dask worker, against this process.

Run: ``python benchmarks/bench_dask_draw.py [--n 2000] [--repeat 5]``. Times
``cyltrack.sweep.montecarlo.draw`` (a rollout's seeds and its validated, perturbed plant: the
Python a sweep runs per rollout around the compiled batch) per call, best of ``--repeat``:
in this process; in a ``LocalCluster`` worker (one process, one thread) as a task; and in the
same worker through ``client.run``, which runs it in the worker's main thread with its event
loop blocked. The difference between the last two is why a cheap law (SMC) pays more for Dask
with small chunks (README, Speed).
"""

from __future__ import annotations

import argparse
import time


def draw_us(n: int, repeat: int) -> float:
    """Best time of one ``draw`` for physical/sinusoid, ±20 % on masses and I3, in µs."""
    from cyltrack.scenarios import get
    from cyltrack.sweep.montecarlo import draw
    from cyltrack.sweep.spec import parse

    sc = get("physical/sinusoid")
    spec = parse("mass=0.2,inertia=0.2")
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for i in range(n):
            draw(spec, sc.plant, 0, i)
        best = min(best, time.perf_counter() - t0)
    return best / n * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    from distributed import Client, LocalCluster

    print(f"this process                    {draw_us(a.n, a.repeat):6.1f} µs per draw")
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        task = client.submit(draw_us, a.n, a.repeat, pure=False).result()
        (run,) = client.run(draw_us, a.n, a.repeat).values()
        print(f"Dask worker, as a task          {task:6.1f} µs per draw")
        print(f"Dask worker, through client.run {run:6.1f} µs per draw")


if __name__ == "__main__":
    main()
