"""What the commands print: rich tables sized for an 80-column terminal.

The files a command writes (metrics.md, claims.md, the CSVs) keep every column; the terminal gets
the columns a reader compares, with short headers, numbers to 3-4 significant digits and a
caption that says what a blank cell means, so no row wraps mid-way at 80 columns (rich wraps a
long cell inside its own column instead).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import pandas as pd
from rich import box
from rich.markup import escape
from rich.table import Table

#: the caption under a metrics table: why a cell may be blank (cyltrack.metrics' definitions)
BLANKS = ("settle: blank where the error never stays within 2 % of the motion by the window's "
          "end; overshoot: blank where the reference moves (no step to overshoot). "
          "τ in N·m (joint 1) and N; TV: total variation of τ per second. All columns: "
          "metrics.csv.")


def _num(v: Any, digits: int = 3) -> str:
    v = float(v)
    return "" if math.isnan(v) else f"{v:.{digits}g}"


def _table(title: str, caption: str | None = None) -> Table:
    return Table(title=title, caption=caption, box=box.SIMPLE_HEAD, pad_edge=False,
                 padding=(0, 1), caption_justify="left")


def metrics_tables(df: pd.DataFrame) -> list[Table]:
    """One table per scenario of a metrics frame (:func:`cyltrack.report.tables.frame`): a row
    per controller and joint with RMSE, max |e|, settling time, overshoot, peak τ and τ's total
    variation; a diverged run is marked on its name."""
    out = []
    for scenario, part in df.groupby("scenario", sort=False):
        tab = _table(f"{scenario} (score window)", BLANKS)
        for col in ("controller", "j", "RMSE", "max |e|", "settle s", "over %", "peak |τ|",
                    "TV τ/s"):
            tab.add_column(col, justify="left" if col == "controller" else "right",
                           overflow="fold")
        for r in part.itertuples(index=False):
            name = escape(str(r.controller)) + (" [red](diverged)[/red]" if r.diverged else "")
            tab.add_row(name, str(r.joint), _num(r.rmse), _num(r.max_abs_error),
                        _num(r.settling_time), _num(r.overshoot), _num(r.peak_tau),
                        _num(r.chattering))
        out.append(tab)
    return out


def claims_table(items: Sequence[Any]) -> Table:
    """The claims (:class:`cyltrack.report.tables.Claim`) as claims.md lists them."""
    tab = _table("the paper's claims, judged on paired samples",
                 "ratio: the other law's mean over ASMC-NN's (> 1: ASMC-NN lower), 95 % "
                 "bootstrap interval; all columns: claims.csv")
    tab.add_column("claim", ratio=3, overflow="fold")
    tab.add_column("window", no_wrap=True)
    tab.add_column("n", justify="right", no_wrap=True)
    tab.add_column("measured", ratio=4, overflow="fold")
    tab.add_column("verdict", ratio=2, overflow="fold")
    for c in items:
        tab.add_row(escape(c.claim), escape(c.window), str(c.n), escape(c.measured),
                    escape(c.verdict))
    return tab


def sweep_table(title: str, summary: pd.DataFrame) -> Table:
    """``cyltrack sweep``'s summary: RMSE median, p95 and worst, and peak |τ| p95 per joint."""
    tab = _table(title, "div: diverged of n. Every column: summary.csv")
    for col in ("controller", "j", "div", "RMSE p50", "RMSE p95", "RMSE worst", "|τ| p95"):
        tab.add_column(col, justify="left" if col == "controller" else "right",
                       overflow="fold")
    for _, r in summary.iterrows():
        tab.add_row(escape(str(r.controller)), str(r.joint), f"{r.diverged}/{r.n}",
                    *(_num(r[c], 4) for c in ("rmse_median", "rmse_p95", "rmse_worst",
                                              "peak_tau_p95")))
    return tab


def league_tables(title: str, league: pd.DataFrame, reference: str, unit: str
                  ) -> list[Table]:
    """``cyltrack benchmark``'s league, in two tables that share the controller column: the
    tracking verdict, then the constraints and robustness."""
    track = _table(title, f"kept: the gain set returned (a study's, the defaults, or none "
                          f"that met every bound on the held-out plants); ratio = mean / "
                          f"mean({reference}), 95 % BCa interval; all columns: league.csv")
    for col in ("controller", "kept", f"held-out [{unit}]", "ratio [95 % CI]", "verdict",
                "defaults"):
        track.add_column(col, justify="left" if col in ("controller", "verdict") else "right",
                         overflow="fold")
    cons = _table("constraints and robustness of the kept gains",
                  "peak, chatter: over their bounds (≤ 1 feasible); spread: the studies' "
                  "held-out means; dt/delay: worst ratio on the sampled-data grid")
    for col in ("controller", "feasible", "div", "in bounds", "peak", "chatter", "spread",
                "dt/delay"):
        cons.add_column(col, justify="left" if col == "controller" else "right",
                        overflow="fold")
    for _, r in league.iterrows():
        name = escape(str(r.controller))
        ci = "" if r.controller == reference else f" [{r.ci_low:.3g}, {r.ci_high:.3g}]"
        kept = str(r.kept) if r.kept != "none" else "[red]none[/red]"
        track.add_row(name, kept, _num(r.heldout_mean, 4), f"{r.ratio:.3g}{ci}", str(r.verdict),
                      _num(r.defaults_mean) + (" [yellow]better[/yellow]"
                                               if r.defaults_better else ""))
        worst = ("" if r.sampled_worst != r.sampled_worst else
                 f"×{r.sampled_worst:.3g}" + (f" ({r.sampled_diverged} div)"
                                              if r.sampled_diverged else ""))
        cons.add_row(name, "yes" if r.tuned_feasible else "[red]no[/red]", str(r.diverged),
                     str(r.within_bounds), _num(r.peak_ratio), _num(r.tv_ratio),
                     f"{r.replicates_min:.3g}…{r.replicates_max:.3g}", worst)
    return [track, cons]
