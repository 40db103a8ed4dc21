"""Every law on the limited mismatch scenario at its defaults: error, chattering, effort, margins.

Run: ``python benchmarks/mismatch_table.py [SCENARIO] [--controllers a,b]`` (default
``physical/mismatch@2``, the mismatch under the arm's actuator limits, and every registered
law). One rollout per law, each with its default gains (and the scenario's overrides, if any)
and the scenario's nominal model. Printed as a Markdown table, per joint (θ1, q2, q3):

- RMSE over the scenario's window (the last 10 s of 20);
- τ variation: the applied τ's total variation per second over the window
  (:func:`cyltrack.metrics.chattering`);
- peak |τ| and the saturation fraction (samples at the actuator limit) over the whole run: the
  actuators see all of it, the learning transient included;
- margins: each sliding-mode law's robustness condition over the window
  (:func:`cyltrack.margins.margins`), as available / required per joint, with the conditions
  that fail; "—" for the laws that state none;
- the run's divergence and joint-limit events, if any.

Only the public API is used, so the same script measures any checkout
(``PYTHONPATH=<checkout>/src``). Name the CPU beside the figures (the table is deterministic on
one machine; its wall time is not part of it).
"""

from __future__ import annotations

import argparse
import platform
import time
import warnings

import numpy as np

import cyltrack as ct
from cyltrack import margins, scenarios


def _fmt(a: np.ndarray, spec: str) -> str:
    return ", ".join(format(float(x), spec) for x in a)


def _margins(res: ct.sim.Result, window: tuple[float, float] | None) -> str:
    items = margins.margins(res, window)
    if not items:
        return "—"
    per_joint: dict[int, float] = {}
    failed = []
    for m in items:
        per_joint[m.joint] = min(per_joint.get(m.joint, np.inf), m.ratio)
        if not m.holds:
            failed.append(f"{m.joint}")
    text = ", ".join(f"{per_joint[j]:.3g}" for j in sorted(per_joint))
    return text + (f" (fails on joint {', '.join(sorted(set(failed)))})" if failed
                   else " (holds)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="physical/mismatch@2")
    ap.add_argument("--controllers", default=",".join(ct.control.names()))
    args = ap.parse_args()
    sc = scenarios.get(args.scenario)
    win = sc.metrics_window
    t0 = time.perf_counter()
    print(f"{sc.id}: {sc.description}; saturation {sc.saturation}; window {win} s; "
          f"{platform.processor() or platform.machine()}")
    print()
    print("| law | RMSE (θ1 rad, q2 m, q3 m) | τ variation (N·m/s, N/s, N/s) | peak τ "
          "(N·m, N, N) | saturation fraction | margins (available / required) | events |")
    print("|---|---|---|---|---|---|---|")
    for name in args.controllers.split(","):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the sampled-data check's warnings: not the table
            res = sc.simulate(name)
        events = [ev.message for ev in res.limit_events]
        if res.divergence is not None:
            events.insert(0, res.divergence.message)
        whole = res.metrics(window=None)
        if res.divergence is None:
            m = sc.metrics(res)
            rmse, tv = _fmt(m["rmse"], ".3g"), _fmt(m["chattering"], ".3g")
            marg = _margins(res, win)
        else:
            rmse = tv = marg = "diverged"
        print(f"| {name} | {rmse} | {tv} | {_fmt(whole['peak_tau'], '.4g')} | "
              f"{_fmt(whole['saturation_fraction'], '.3f')} | {marg} | "
              f"{'; '.join(events) or 'none'} |")
    print()
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
