"""Does the batch get two cores' worth from two threads? CPU time per lane and period, and
rollouts/s, for one thread against two, and two single-threaded processes against one process
of two threads.

Run: ``python benchmarks/bench_threads.py [--laws smc,asmc-nn] [--n 4000]``. The batch is
bench_sim's (physical sinusoid, 10 s at 1 kHz, ±20 % masses, ``simulate_batch`` with its
defaults). First, in this process, the batch on one numba thread and on two (``numba.
set_num_threads``), twice each: wall time and this process's CPU time, as ns of CPU per lane
and period. Then the batch split in two halves, each in its own process on one thread, started
together, against the whole batch in one process on two threads (each process warms its cache
and builds its plants first, then they start on the same clock tick). Name the CPU beside the
figures.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

_ONE = r'''
import sys, time
import numpy as np, numba, cyltrack as ct
sys.path.insert(0, sys.argv[5])
from bench_sim import REF, T
law, th, n, start = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
arm = ct.CylindricalArm()
rng = np.random.default_rng(0)
plants = [arm.perturbed(rng, 0.2) for _ in range(n)]
ctrl = ct.control.make(law)
ct.simulate_batch(plants[:2], ctrl, REF, T, nominal=arm)
numba.set_num_threads(th)
while time.time() < start:
    time.sleep(0.001)
t0 = time.perf_counter()
ct.simulate_batch(plants, ctrl, REF, T, nominal=arm)
print(time.perf_counter() - t0)
'''


def in_process(law: str, n: int) -> None:
    import numba
    import numpy as np

    import cyltrack as ct
    from bench_sim import REF, T

    arm = ct.CylindricalArm()
    rng = np.random.default_rng(0)
    plants = [arm.perturbed(rng, 0.2) for _ in range(n)]
    ctrl = ct.control.make(law)
    ct.simulate_batch(plants[:2], ctrl, REF, T, nominal=arm)
    periods = round(T / 1e-3)
    for th in (1, 2, 1, 2):
        numba.set_num_threads(th)
        c0, t0 = time.process_time(), time.perf_counter()
        ct.simulate_batch(plants, ctrl, REF, T, nominal=arm)
        cpu, wall = time.process_time() - c0, time.perf_counter() - t0
        print(f"{law:8s} {th} thread(s): {n / wall:7.0f} rollouts/s, "
              f"{cpu * 1e9 / (n * periods):6.1f} ns of CPU per lane and period")
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def processes(law: str, n: int) -> None:
    here = str(Path(__file__).parent)
    for _ in range(2):
        start = time.time() + 25  # each process has set up by then
        ps = [subprocess.Popen([sys.executable, "-c", _ONE, law, "1", str(n // 2), str(start),
                                here], stdout=subprocess.PIPE, text=True) for _ in range(2)]
        halves = max(float(p.communicate()[0]) for p in ps)
        whole = float(subprocess.run([sys.executable, "-c", _ONE, law, "2", str(n),
                                      str(time.time() + 25), here], stdout=subprocess.PIPE,
                                     text=True, check=True).stdout)
        print(f"{law:8s} two 1-thread processes {n / halves:7.0f} rollouts/s, one 2-thread "
              f"process {n / whole:7.0f} rollouts/s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--laws", default="smc,asmc-nn")
    ap.add_argument("--n", type=int, default=4000)
    a = ap.parse_args()
    for law in a.laws.split(","):
        n = a.n if law == "smc" else a.n // 4
        in_process(law, n)
        processes(law, n)


if __name__ == "__main__":
    main()
