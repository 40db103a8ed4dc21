"""Copy the results of ``cyltrack benchmark`` runs into the package as the shipped tuned gains.

    python benchmarks/ship_tuned_gains.py OUT [OUT ...] --note "what machine, what load, how long"

For each benchmark output directory OUT (its ``benchmark.json`` names the scenario), writes
``src/cyltrack/data/gains/<id, / as _>.toml`` (the run's ``gains.toml`` with ``--note`` and the
command added to its provenance comments), ``.league.csv`` (the league: held-out means, ratios
and intervals) and ``.fronts.csv`` (each law's non-dominated trials,
:func:`cyltrack.sweep.benchmark.fronts`). ``cyltrack reproduce`` judges the claims with them and
shows the league and the fronts in report.html; :func:`cyltrack.sweep.benchmark.shipped_gains`
reads them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd

from cyltrack.sweep import benchmark as bm

DEST = Path(__file__).resolve().parents[1] / "src" / "cyltrack" / "data" / "gains"


def ship(out: Path, note: str, command: str) -> list[Path]:
    manifest = json.loads((out / "benchmark.json").read_text())
    stem = bm.slug(manifest["scenario"])
    DEST.mkdir(parents=True, exist_ok=True)
    head = [f"# produced by: {command}", *(f"# {line}" for line in note.splitlines())]
    toml = DEST / f"{stem}.toml"
    toml.write_text("\n".join(head) + "\n" + (out / "gains.toml").read_text())
    league = DEST / f"{stem}.league.csv"
    pd.read_csv(out / "league.csv").to_csv(league, index=False)
    fronts = DEST / f"{stem}.fronts.csv"
    bm.fronts(pd.read_csv(out / "trials.csv")).to_csv(fronts, index=False)
    return [toml, league, fronts]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="+", type=Path, help="cyltrack benchmark output directories")
    ap.add_argument("--note", required=True, help="provenance: machine, load, wall time")
    ap.add_argument("--command", default="cyltrack benchmark {scenario} --controllers "
                    "asmc-nn,smc,fsmc (default budget)",
                    help="the command that produced each run ({scenario}: its id)")
    args = ap.parse_args()
    for out in args.out:
        sid = json.loads((out / "benchmark.json").read_text())["scenario"]
        for p in ship(out, args.note, args.command.format(scenario=sid)):
            print(p)


if __name__ == "__main__":
    main()
