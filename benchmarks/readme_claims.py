"""The README's claims table, from a ``cyltrack reproduce`` output's ``claims.csv``.

Run: ``python benchmarks/readme_claims.py [cyltrack-out/claims.csv]``; paste what it prints under
"The paper's claims beside what was measured". One row a claim, the defaults and the tuned gains
side by side.
"""

from __future__ import annotations

import csv
import sys
from collections import defaultdict


def cell(row: dict[str, str]) -> str:
    a, b = float(row["estimate_a"]), float(row["estimate_b"]) if row["estimate_b"] else None
    if row["metric"] == "settled":
        n = int(row["n"])
        settled = round(float(row["ratio"]) * n)
        return f"{settled} of {n} settle; worst {a:.3g} s"
    return (f"{a:.3g} vs {b:.3g}; {float(row['ratio']):.3g} "
            f"[{float(row['ci_low']):.3g}, {float(row['ci_high']):.3g}]")


def main(path: str) -> None:
    rows: dict[str, dict[str, dict[str, str]]] = defaultdict(dict)
    with open(path, newline="", encoding="utf-8") as f:
        for r in csv.DictReader(f):
            rows[r["claim"]][r["gains"]] = r
    print("| claim | window | n | defaults: RMSE ASMC-NN vs other; ratio [95 % CI] | verdict "
          "| tuned: RMSE ASMC-NN vs other; ratio [95 % CI] | verdict |")
    print("|---|---|---|---|---|---|---|")
    for claim, by in rows.items():
        d, t = by.get("defaults"), by.get("tuned")
        first = d or t
        assert first is not None
        out = [claim, first["window"], first["n"]]
        for r in (d, t):
            out += [cell(r), r["verdict"]] if r else ["—", "—"]
        print("| " + " | ".join(out) + " |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "cyltrack-out/claims.csv")
