"""Dask's overhead against the local executor, on an external cluster of worker processes.

Run: ``python benchmarks/bench_dask.py [--n 10000] [--chunks 250,1000] [--repeat 2]``.
Scenario physical/sinusoid (10 s at 1 kHz), ±20 % on masses and I3, per controller (ASMC-NN,
SMC) and chunk size: the sweep on the local executor (this process; the batch engine on every
core through numba's ``prange``), then the same sweep through a ``dask scheduler`` and
``--workers`` ``dask worker`` processes of one thread each, started as separate processes on
127.0.0.1 as a user would (each worker's chunks run with one numba thread, see
:mod:`cyltrack.sweep.executors`). Wall times are the best of ``--repeat``, local and Dask
interleaved so a change in the machine's load hits both; each is preceded by a warm-up on the
same executor (compilation, worker start-up and the workers' first imports are not counted), and
the two results are checked to be identical bit for bit.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from cyltrack.sweep import run

# the launcher the tests use (separate processes, process groups killed on the way out)
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from dask_cluster import external_cluster  # noqa: E402


def timed(fn: object) -> tuple[float, pd.DataFrame]:
    t0 = time.perf_counter()
    df = fn()  # type: ignore[operator]
    return time.perf_counter() - t0, df


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000, help="rollouts per controller")
    ap.add_argument("--duration", type=float, default=10.0, help="rollout length, s")
    ap.add_argument("--chunks", default="250,1000", help="chunk sizes to time")
    ap.add_argument("--controllers", default="asmc-nn,smc")
    ap.add_argument("--workers", type=int, default=2, help="dask worker processes")
    ap.add_argument("--repeat", type=int, default=2)
    a = ap.parse_args()
    names = [s.strip() for s in a.controllers.split(",")]
    chunks = [int(c) for c in a.chunks.split(",")]
    kw = {"vary": "mass=0.2,inertia=0.2", "seed": 0, "duration": a.duration}
    print(f"physical/sinusoid, {a.n} rollouts x {a.duration} s at 1 kHz; {os.cpu_count()} "
          f"cores; Dask: {a.workers} worker processes x 1 thread; load before: "
          f"{os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as logs, \
            external_cluster(Path(logs), workers=a.workers) as cl:
        for name in names:
            for chunk in chunks:
                ckw = {**kw, "controllers": [name], "chunk": chunk}
                run("physical/sinusoid", 2 * a.workers, **{**ckw, "chunk": 1})
                run("physical/sinusoid", 2 * a.workers, scheduler=cl.address,
                    **{**ckw, "chunk": 1})
                best_l = best_d = float("inf")
                for _ in range(max(1, a.repeat)):
                    t, df_l = timed(lambda c=ckw: run("physical/sinusoid", a.n, **c))
                    best_l = min(best_l, t)
                    t, df_d = timed(lambda c=ckw: run("physical/sinusoid", a.n,
                                                      scheduler=cl.address, **c))
                    best_d = min(best_d, t)
                    pd.testing.assert_frame_equal(df_l, df_d, check_exact=True)
                print(f"{name:8s} chunk {chunk:5d}  local {a.n / best_l:8.1f} rollouts/s  "
                      f"dask {a.n / best_d:8.1f} rollouts/s  overhead "
                      f"{100 * (best_d / best_l - 1):+6.1f} %  identical  "
                      f"(load {os.getloadavg()[0]:.2f})", flush=True)


if __name__ == "__main__":
    main()
