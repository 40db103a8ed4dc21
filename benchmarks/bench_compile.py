"""What a cold cache costs: each compiled item of a run, compiled in turn into a fresh cache.

Run: ``python benchmarks/bench_compile.py [ITEM ...]``. The items are those of
:mod:`cyltrack.sim.warmup`: ``one`` (the single-rollout engine), ``batch`` (the batch engine
and its 64-lane group) and ``law:<name>`` (default: every law of the package, then ``one`` and
``batch``). The cache is a new temporary directory (``CYLTRACK_CACHE_DIR``, set before cyltrack
is imported), so nothing comes from an earlier run; items compiled earlier in the list are
reused by later ones, as in a run (ASMC-NN reuses SMC's loops when it comes after it). Prints
the wall time of each. Against itself only: there is no reference implementation to compare a
compiler with, so name the CPU and the load beside the figures.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="cyltrack-bench-compile-") as cache:
        os.environ["CYLTRACK_CACHE_DIR"] = cache
        from cyltrack import control
        from cyltrack.sim.warmup import compile_item

        items = sys.argv[1:] or [*(f"law:{n}" for n in control.names()), "one", "batch"]
        total = 0.0
        for item in items:
            t0 = time.perf_counter()
            compile_item(item)
            dt = time.perf_counter() - t0
            total += dt
            print(f"{item:22s} {dt:7.1f} s", flush=True)
        print(f"{'all':22s} {total:7.1f} s")


if __name__ == "__main__":
    main()
