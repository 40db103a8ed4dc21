"""``cyltrack run SCENARIO`` against its simulations alone, warm cache.

Run: ``python benchmarks/bench_run.py [SCENARIO] [--repeat R] [-- extra run options]``. In one
process, after one warm-up of each: the whole command through typer's runner (the scenario's
controllers, every output it writes, the report included) and the same scenario's simulations
alone (``Scenario.simulate`` per controller, as ``run`` calls them), interleaved, best of R
each, so the machine's load falls on both alike. Prints both times and their ratio. Name the
CPU and the load beside the figures.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

from typer.testing import CliRunner

from cyltrack import scenarios
from cyltrack.cli import app
from cyltrack.cli.app import DEFAULT_CONTROLLERS


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scenario", nargs="?", default="physical/mismatch")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("extra", nargs="*", help="options passed to `cyltrack run` (after --)")
    args = ap.parse_args()
    sc = scenarios.resolve(args.scenario)
    names = list(sc.controllers or DEFAULT_CONTROLLERS)
    runner = CliRunner()
    with tempfile.TemporaryDirectory() as tmp:
        argv = ["run", args.scenario, "--out", str(Path(tmp) / "o"), *args.extra]

        def command() -> None:
            res = runner.invoke(app, argv)
            if res.exit_code not in (0, 1):
                raise SystemExit(res.output)

        def simulations() -> None:
            for name in names:
                sc.simulate(name)

        command()
        simulations()
        best_cmd = best_sim = math.inf
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            command()
            best_cmd = min(best_cmd, time.perf_counter() - t0)
            t0 = time.perf_counter()
            simulations()
            best_sim = min(best_sim, time.perf_counter() - t0)
    print(f"cyltrack run {args.scenario} {' '.join(args.extra)}: {best_cmd:.2f} s; its "
          f"{len(names)} simulations alone: {best_sim:.2f} s; ratio {best_cmd / best_sim:.2f}")


if __name__ == "__main__":
    main()
