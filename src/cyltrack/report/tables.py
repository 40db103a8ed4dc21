"""Tables from results: the metrics frame (one row per scenario × controller × joint), its
Markdown, and the paper's claims beside what was measured.

Columns of ``metrics.csv`` (SI units; overshoot in %; ``settling_time`` empty where the error
never settles): :data:`COLUMNS`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from cyltrack.metrics import METRIC_NAMES

COLUMNS = ("scenario", "controller", "joint", *METRIC_NAMES, "diverged")
MD_COLUMNS = ("scenario", "controller", "joint", "rmse", "max_abs_error", "settling_time",
              "overshoot", "peak_tau", "chattering", "diverged")


def rows(scenario_id: str, controller: str, metrics: Mapping[str, Any], diverged: bool
         ) -> list[dict[str, Any]]:
    """Three rows (one per joint) of ``metrics`` (name → (3,) array)."""
    out = []
    for j in range(3):
        row: dict[str, Any] = {"scenario": scenario_id, "controller": controller, "joint": j + 1}
        for k in METRIC_NAMES:
            row[k] = float(np.asarray(metrics[k])[j])
        row["diverged"] = bool(diverged)
        out.append(row)
    return out


def frame(all_rows: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    return pd.DataFrame(list(all_rows), columns=list(COLUMNS))


def _cell(v: Any) -> str:
    if isinstance(v, bool | np.bool_):
        return str(bool(v))
    if isinstance(v, float | np.floating):
        return "" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def markdown(df: pd.DataFrame, columns: Sequence[str] = MD_COLUMNS) -> str:
    """A Markdown table of ``columns`` (numbers to 4 significant digits, NaN empty)."""
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for rec in df[list(columns)].itertuples(index=False):
        lines.append("| " + " | ".join(_cell(v) for v in rec) + " |")
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class Claim:
    """One claim on one joint, judged on paired samples (:data:`CLAIM_COLUMNS`), with what
    stands beside the error figure (``beside``: chattering, peak τ and saturation fraction of
    each controller, means over the samples), each controller's divergences (k of n), and the
    gain set both laws ran with (``gains``: :data:`DEFAULTS` or :data:`TUNED`)."""

    claim: str
    scenario: str
    controller_a: str
    controller_b: str
    metric: str
    window: str
    n: int
    estimate_a: float
    estimate_b: float
    ratio: float
    ci_low: float
    ci_high: float
    verdict: str
    beside: str = ""
    diverged_a: tuple[int, int] = (0, 0)
    diverged_b: tuple[int, int] = (0, 0)
    gains: str = "defaults"

    @property
    def measured(self) -> str:
        """The estimates as one line (for the report's table)."""
        if self.metric == "settled":
            return (f"{round(self.ratio * self.n)} of {self.n} samples settle by "
                    f"{self.estimate_b:g} s without overshoot (rate {self.ratio:.3g}, 95 % CI "
                    f"[{self.ci_low:.3g}, {self.ci_high:.3g}]); worst 2 % settling time "
                    f"{self.estimate_a:.3g} s")
        return (f"mean {self.metric} {self.controller_a} {self.estimate_a:.3g} vs "
                f"{self.controller_b} {self.estimate_b:.3g}; ratio {self.ratio:.3g} "
                f"[{self.ci_low:.3g}, {self.ci_high:.3g}] (n = {self.n})"
                + (f"; {self.beside}" if self.beside else ""))


#: the gain sets a claim is judged with: the laws' defaults (with the scenario's overrides), and
#: the tuned gains shipped with cyltrack (cyltrack.sweep.benchmark.shipped_gains)
DEFAULTS, TUNED = "defaults", "tuned"
#: the columns of claims.csv
CLAIM_COLUMNS = ("claim", "gains", "scenario", "controller_a", "controller_b", "metric",
                 "window", "n", "estimate_a", "estimate_b", "ratio", "ci_low", "ci_high", "verdict")
JOINTS = ("θ1", "q2", "q3")
#: the claims comparing ASMC-NN with another law on RMSE in the score window
_RMSE_CLAIMS = (("paper/sinusoid@1", "lower tracking error"),
                ("paper/disturbance@1", "lower error under the joint-3 disturbance"),
                ("paper/uncertain@1", "lower error on the uncertain trajectory"))


def _window_text(sc: Any) -> str:
    w = getattr(sc, "metrics_window", None)
    if w is None:
        return f"[0, {sc.duration:g}] s (whole run)"
    return f"[{w[0]:g}, {w[1]:g}] s"


def _one(pm: pd.DataFrame, ctrl: str, joint: int) -> pd.DataFrame:
    return pm[(pm.controller == ctrl) & (pm.joint == joint)].sort_values("sample")


def _beside(a: pd.DataFrame, b: pd.DataFrame, names: tuple[str, str]) -> str:
    parts = []
    for col, label in (("chattering", "τ variation"), ("peak_tau", "peak τ"),
                       ("saturation_fraction", "saturated")):
        ma, mb = a[col].mean(), b[col].mean()
        if math.isnan(ma) and math.isnan(mb):  # saturation_fraction of a run without limits
            parts.append(f"{label} n/a (no actuator limit)")
        else:
            parts.append(f"{label} {ma:.3g} vs {mb:.3g}")
    return f"{names[0]} vs {names[1]}: " + ", ".join(parts)


def claims(paired: Mapping[str, tuple[Any, pd.DataFrame]], *, seed: int = 0,
           gains: str = DEFAULTS) -> list[Claim]:
    """Each claim of the paper that the scenarios and controllers of ``paired`` can test, per
    joint, judged on paired samples (scenario id → (scenario, :func:`cyltrack.sweep.paired.
    paired_metrics` frame)), the laws having run with the gain set ``gains`` (its label):

    * paper/constant: ASMC-NN settles to the 2 % band within 0.5 s with no overshoot (below
      1e-3 %). ``ratio`` is the fraction of samples that do, with its Clopper–Pearson interval,
      ``estimate_a`` the worst settling time (inf: one never settles), ``estimate_b`` the
      claimed 0.5 s; "holds" needs every sample (a claim about every plant of the scenario's
      uncertainty);
    * sinusoid, disturbance, uncertain: ASMC-NN's RMSE in the score window lower than SMC's and
      fuzzy SMC's: ``ratio`` = mean RMSE of the other law / ASMC-NN's over the pairs where
      neither diverged, with a 95 % BCa bootstrap interval, and the verdict of
      :func:`cyltrack.stats.verdict` against the scenario's resolution floor.
    """
    from cyltrack import stats

    out: list[Claim] = []
    sc_c = paired.get("paper/constant@1")
    if sc_c is not None and "asmc-nn" in set(sc_c[1].controller):
        sc, pm = sc_c
        for j in (1, 2, 3):
            a = _one(pm, "asmc-nn", j)
            ok = ((a.settling_time <= 0.5) & (a.overshoot <= 1e-3) & ~a.diverged).to_numpy()
            n, k = len(a), int(ok.sum())
            lo, hi = stats.clopper_pearson(k, n)
            worst = float(np.nan_to_num(a.settling_time.to_numpy(), nan=math.inf).max())
            out.append(Claim(
                f"paper/constant@1: ASMC-NN settles within 0.5 s, no overshoot, on {JOINTS[j-1]}",
                "paper/constant@1", "asmc-nn", "", "settled", _window_text(sc), n, worst, 0.5,
                k / n, lo, hi, stats.HOLDS if k == n else stats.DOES_NOT_HOLD,
                diverged_a=(int(a.diverged.sum()), n), gains=gains))
    for sc_id, what in _RMSE_CLAIMS:
        if sc_id not in paired:
            continue
        sc, pm = paired[sc_id]
        ctrls = set(pm.controller)
        if "asmc-nn" not in ctrls:
            continue
        for other in ("smc", "fsmc"):
            if other not in ctrls:
                continue
            for j in (1, 2, 3):
                a, b = _one(pm, "asmc-nn", j), _one(pm, other, j)
                keep = ~(a.diverged.to_numpy() | b.diverged.to_numpy())
                text = f"{sc_id}: ASMC-NN {what} than {other.upper()} on {JOINTS[j - 1]}"
                div_a, div_b = (int(a.diverged.sum()), len(a)), (int(b.diverged.sum()), len(b))
                if keep.sum() < 2:
                    out.append(Claim(text, sc_id, "asmc-nn", other, "rmse", _window_text(sc),
                                     int(keep.sum()), float("nan"), float("nan"), float("nan"),
                                     float("nan"), float("nan"), "too few runs that did not "
                                     "diverge", diverged_a=div_a, diverged_b=div_b,
                                     gains=gains))
                    continue
                r = stats.paired_ratio(a.rmse.to_numpy()[keep], b.rmse.to_numpy()[keep],
                                       seed=seed)
                out.append(Claim(text, sc_id, "asmc-nn", other, "rmse", _window_text(sc), r.n,
                                 r.estimate_a, r.estimate_b, r.ratio, r.ci_low, r.ci_high,
                                 stats.verdict(r, sc.metrics_resolution[j - 1]),
                                 _beside(a[keep], b[keep], ("ASMC-NN", other.upper())),
                                 div_a, div_b, gains))
    return out


def claims_frame(items: Sequence[Claim]) -> pd.DataFrame:
    """claims.csv: one row per claim and joint, :data:`CLAIM_COLUMNS`."""
    return pd.DataFrame([{c: getattr(x, c) for c in CLAIM_COLUMNS} for x in items],
                        columns=list(CLAIM_COLUMNS))


def divergence_frame(paired: Mapping[str, tuple[Any, pd.DataFrame]],
                     gains: str = DEFAULTS) -> pd.DataFrame:
    """Per scenario × controller: the gain set, n, diverged and the divergence rate's
    Clopper–Pearson 95 % interval."""
    from cyltrack import stats

    recs = []
    for sc_id, (_, pm) in paired.items():
        for ctrl, g in pm[pm.joint == 1].groupby("controller", sort=False):
            n, k = len(g), int(g.diverged.sum())
            lo, hi = stats.clopper_pearson(k, n)
            recs.append({"scenario": sc_id, "controller": ctrl, "gains": gains, "n": n,
                         "diverged": k, "rate": k / n, "ci_low": lo, "ci_high": hi})
    return pd.DataFrame(recs, columns=["scenario", "controller", "gains", "n", "diverged",
                                       "rate", "ci_low", "ci_high"])


#: what each gain set's table in claims.md says of it
GAIN_SETS = {
    DEFAULTS: "With the defaults: each law's defaults of `cyltrack.control` (see each law's "
              "docstring) with the scenario's overrides.",
    TUNED: "With the tuned gains: each law's gains kept by `cyltrack benchmark` on the "
           "scenario and shipped with cyltrack (`cyltrack/data/gains/`, "
           "`cyltrack.sweep.benchmark.shipped_gains`; each file states its budget and "
           "constraints), the same set on every draw; only the laws with a shipped set are run "
           "with it."}


def claims_markdown(items: Sequence[Claim], margins: pd.DataFrame | None = None,
                    divergences: pd.DataFrame | None = None) -> str:
    """claims.md: a claims table (from paired samples) per gain set (:data:`GAIN_SETS`), the
    divergence rates, then (given ``margins``, a :func:`cyltrack.margins.frame` with a scenario
    column) every robustness condition that did not hold, so a verdict is not read as covered
    by a guarantee it is not."""
    out = ["# The paper's claims beside what was measured", "",
           "Consistent plant, corrected laws. Each claim is judged per joint on n paired "
           "samples of the scenario's uncertainty (its `[vary]` table: every controller on the "
           "same draws), scored in the scenario's window, once with the defaults and once with "
           "the tuned gains; `ratio` is the other law's mean RMSE over "
           "ASMC-NN's (> 1: ASMC-NN lower) with a 95 % bootstrap interval; *below resolution* "
           "means both errors, or their difference, lie under the arm's encoder resolution. "
           "Also in `claims.csv` (its `gains` column says which set).", ""]
    if not items:
        out.append("No claim of the paper concerns these scenarios and controllers (the claims "
                   "are about ASMC-NN on the paper/* scenarios).")
    for label, text in GAIN_SETS.items():
        these = [c for c in items if c.gains == label]
        if not these:
            continue
        out += [f"## {text.split(':')[0]}", "", text, "",
                "| claim | window | n | measured | verdict |", "|---|---|---|---|---|"]
        out += [f"| {c.claim} | {c.window} | {c.n} | {c.measured} | {c.verdict} |"
                for c in these]
        out.append("")
    if divergences is not None and len(divergences):
        out += ["", "## Divergences", "",
                "| scenario | controller | gains | diverged | rate (95 % CI) |",
                "|---|---|---|---|---|"]
        out += [f"| {r.scenario} | {r.controller} | {r.gains} | {r.diverged} of {r.n} | "
                f"{r.rate:.3g} [{r.ci_low:.3g}, {r.ci_high:.3g}] |"
                for r in divergences.itertuples()]
    if margins is not None:
        out += ["", "## Robustness conditions", "",
                "Each sliding-mode law's stated condition per joint (`margins.csv`, "
                "`cyltrack.margins`), checked against the true lumped uncertainty Δ of each run "
                "over the scenario's window."]
        bad = margins[~margins.holds.astype(bool)]
        if len(margins) == 0:
            out += ["", "No run of these controllers states such a condition."]
        elif len(bad) == 0:
            out += ["", f"All {len(margins)} hold."]
        else:
            out += ["", f"{len(bad)} of {len(margins)} do not hold: there the law's convergence "
                    "guarantee does not cover the run (its result may still be good).", "",
                    "| scenario | controller | joint | condition | available | required |",
                    "|---|---|---|---|---|---|"]
            out += [f"| {r.scenario} | {r.controller} | {r.joint} | {r.condition} | "
                    f"{r.available:.4g} | {r.required:.4g} |" for r in bad.itertuples()]
    out += ["", "The printed model and the printed laws are audited in `audit/`."]
    return "\n".join(out) + "\n"
