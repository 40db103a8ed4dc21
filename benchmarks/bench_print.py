"""Printing speed: tracking real G-code with ASMC-NN, each case a whole fresh process.

Run: ``python benchmarks/bench_print.py [--repeat N] [--layer L] [--skip-full]``. Cases (each
``--repeat`` times in a child process; the best wall time, the child's user+system CPU time
and its peak resident memory from ``resource.getrusage(RUSAGE_CHILDREN)`` are printed):

1. ``track layer``: one layer of the PrusaSlicer cube, ``python -c`` through the API
   (``prepare_job``, ``cyltrack.simulate``, ``PrintJob.contour``) — import, read the whole
   file, place, time, simulate with ASMC-NN, contour error; no figures. Target
   ≤ 2 s with a warm Numba cache (the first run fills it).
2. ``cli layer``: the same layer through ``cyltrack print --controller asmc-nn --layers L``,
   which also writes the CSVs, three figures and the GIF (matplotlib).
3. ``cli whole file``: all 74 layers (1100 s of printing, 1.1 M control steps) through the
   CLI. Target ≤ 30 s and ≤ 4 GB peak memory.

Numbers depend on the machine and its load: run on a quiet machine, and compare the CPU time
(user+sys) as well as the wall time.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CUBE = (Path(__file__).resolve().parents[2] / "shared" / "data" / "gcode"
        / "prusaslicer-2.5-cube" / "Form-Kubus.gcode")

TRACK = """
import cyltrack as ct
from cyltrack.printing.job import prepare_job, contour_statistics
job = prepare_job({file!r}, layers=({layer},))
arm = ct.CylindricalArm()
res = ct.simulate(arm, ct.control.make("asmc-nn"), job.reference, job.duration, q0=job.q0,
                  qd0=job.qd0, dt_control=job.dt, nominal=arm)
ce = job.contour(res.q)
st = contour_statistics(ce.distance, ce.extruding)
print(f"{{job.duration:.1f}} s printed, contour RMS {{st['rmse'] * 1e6:.3g}} um, "
      f"max {{st['max'] * 1e6:.3g}} um while extruding")
"""


def run_child(argv: list[str]) -> tuple[float, float, float, str]:
    """(wall s, CPU s, peak RSS GB, last output line) of one child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(argv, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed ({proc.returncode}):\n{proc.stdout}"
                         f"\n{proc.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    # ru_maxrss of RUSAGE_CHILDREN is the largest child so far (KiB on Linux): run the big case
    # last, or read it per case from /usr/bin/time -v
    peak = after.ru_maxrss / 2**20
    lines = [x for x in proc.stdout.splitlines() if x.strip()]
    return wall, cpu, peak, lines[-1] if lines else ""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--layer", type=int, default=3)
    ap.add_argument("--skip-full", action="store_true", help="skip the whole-file case")
    args = ap.parse_args()
    if not CUBE.is_file():
        raise SystemExit(f"cube file not found at {CUBE}")
    exe = sys.executable
    cli = str(Path(exe).with_name("cyltrack"))
    env_note = f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs, load " \
               f"{os.getloadavg()[0]:.2f}"
    print(f"cube: {CUBE.name}; {env_note}")
    with tempfile.TemporaryDirectory() as tmp:
        cases = [
            ("track layer (python -c)",
             [exe, "-c", TRACK.format(file=str(CUBE), layer=args.layer)]),
            ("cli layer (figures + GIF)",
             [cli, "print", str(CUBE), "--controller", "asmc-nn", "--layers", str(args.layer),
              "--out", str(Path(tmp) / "layer")]),
        ]
        if not args.skip_full:
            cases.append(("cli whole file (figures + GIF)",
                          [cli, "print", str(CUBE), "--controller", "asmc-nn", "--out",
                           str(Path(tmp) / "all")]))
        run_child(cases[0][1])  # warm the Numba cache
        for name, argv in cases:
            best = None
            for _ in range(args.repeat if "whole" not in name else 1):
                res = run_child(argv)
                best = res if best is None or res[0] < best[0] else best
            assert best is not None
            wall, cpu, peak, last = best
            print(f"{name:32s} wall {wall:6.2f} s  cpu {cpu:6.2f} s  peak RSS (max so far) "
                  f"{peak:5.2f} GB  | {last}")
        print("command:", " ".join(cases[-1][1]))


if __name__ == "__main__":
    main()
