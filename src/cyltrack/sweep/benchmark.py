"""``cyltrack benchmark``: every controller tuned with one budget, judged on the same held-out
plants, with intervals.

Protocol, for each controller (every law with a search space unless told otherwise):

1. tune: ``seeds`` independent constrained studies (:func:`cyltrack.sweep.tuning.tune_study`,
   replicates 0 … seeds − 1) of ``trials`` trials on the same ``mc`` tuning plants; keep the
   replicate with the lowest objective among the feasible ones (else the least infeasible);
2. evaluate every replicate's result and the defaults on ``holdout`` held-out plants
   (:func:`cyltrack.sweep.tuning.holdout_seed`: a seed stream apart from the tuning plants'),
   the same plants for every controller, so the comparisons are paired;
3. keep (:func:`cyltrack.sweep.tuning.kept`) the first of the replicates' feasible results
   (best on the tuning plants first), then the defaults, that meets every constraint on the
   held-out plants too; a law where none does keeps nothing (no gains are returned or written
   for it, and the league's ``kept`` column says ``none``). No returned set breaks a bound on
   the held-out plants;
4. with ``robustness``, evaluate the kept gains again at each control period of ``DT_GRID``
   and each delay of ``DELAY_GRID`` control periods (``delay_steps``) on the same plants.

The budget (trials × tuning plants per study, studies per law, held-out plants) is the same for
every law: equal in trials, not in seconds (a trial of ASMC-NN or FSMC costs about 8× one of
SMC). Both objective and constraints are :mod:`~cyltrack.sweep.tuning`'s (SI units, the
scenario's metrics window, actuator and chattering bounds from the plant).

The league (``league.csv``, ``league.md``), sorted by the held-out mean objective: per law the
kept set (``r<k>``, ``defaults`` or ``none``; every other column describes the kept set, or the
chosen replicate's where none is kept), the chosen replicate's feasibility on the tuning
plants, its held-out mean objective and per-joint RMSE,
``ratio`` = mean(law) / mean(reference) over the plants where neither diverged with the BCa
95 % interval of :func:`cyltrack.stats.paired_ratio` and the verdict on "the reference is lower"
(:func:`cyltrack.stats.verdict`, resolution the scenario's ``metrics.atol``), divergences and
the share of held-out rollouts within every bound (Clopper–Pearson intervals), the worst peak
torque and chattering as fractions of their bounds, the spread of the replicates' held-out
means, the defaults' held-out mean and whether the defaults beat the tuned set, and the
sampled-data column: the worst ratio over the grid of the law's own mean to its nominal one.
The reference is ``reference`` if given, else the law with the lowest held-out mean among those
whose tuned set is feasible and never diverged on the held-out plants (else among all).

Files under ``out``: ``benchmark.json`` (the settings; a run with other settings in the same
``out`` is refused), ``studies/<law>/r<k>.db`` (SQLite Optuna studies: an interrupted run
resumes inside a study) and ``r<k>.json`` (a finished study's result), ``eval/<law>/<label>
@<dt>-d<delay>.parquet`` (per-rollout held-out evaluations), then ``league.csv``/``.md``,
``robustness.csv``/``.md``, ``trials.csv`` (every trial of every study), ``fronts.csv`` (each
law's non-dominated trials, :func:`fronts`), ``gains.toml`` (the
kept gains as ``[gains.<law>]`` tables with their provenance as comments: paste them into a
scenario file, or :func:`load_gains`; :func:`shipped_gains` reads the ones shipped with
cyltrack) and ``figures/pareto_chattering.png``,
``figures/pareto_energy.png`` (each law's non-dominated trials: objective against chattering
and against energy, both as fractions of their bounds).

Executors: studies and evaluations are tasks; by default ``workers`` local processes (one per
core, one numba thread each: a study runs its plants as one 64-lane group on one core), or a
Dask cluster (``scheduler``; its workers must see ``out``, where the studies are stored).
Results do not depend on the executor or on interruptions: each trial's sampler is seeded from
the study's finished trials (:mod:`~cyltrack.sweep.tuning`), each rollout from its index.

Default budget (``DEFAULT_BUDGET``): chosen so that ``cyltrack benchmark physical/mismatch``
for all ten laws with the robustness grid finishes within 30 min on a 2-core AMD EPYC; the
measured run is in the README (rerun: ``time cyltrack benchmark physical/mismatch``).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sqlite3
import threading
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cyltrack.sweep import montecarlo as mc_mod
from cyltrack.sweep import tuning
from cyltrack.sweep.executors import ClusterLostError
from cyltrack.sweep.spec import VarySpec

if TYPE_CHECKING:
    import pandas as pd

#: control periods (s) and input delays (control periods) of the sampled-data column
DT_GRID = (1e-3, 5e-4, 1e-4)
DELAY_GRID = (0, 1, 2)
#: seconds per trial of each law on physical/mismatch (8 plants, trajectories saved, one
#: core of the AMD EPYC, ``benchmarks/bench_benchmark.py``): only to start the slow studies first
TRIAL_COST = {"asmc-nn": 0.88, "fsmc": 0.85, "asmc-nn-paper": 0.59, "asmc-gain": 0.24,
              "smc-paper": 0.15, "stsmc": 0.14, "ctc": 0.12, "smc": 0.10, "pid": 0.10,
              "pd-gravity": 0.10}


@dataclass(frozen=True)
class Budget:
    """What every law gets: ``seeds`` studies of ``trials`` trials on ``mc`` tuning plants,
    judged on ``holdout`` held-out plants."""

    trials: int = 60
    mc: int = 16
    seeds: int = 3
    holdout: int = 64

    def __post_init__(self) -> None:
        for name, low in (("trials", 1), ("mc", 1), ("seeds", 1), ("holdout", 2)):
            x = getattr(self, name)
            if isinstance(x, bool) or not isinstance(x, int) or x < low:
                raise ValueError(f"{name}: must be an integer >= {low}, got {x!r}")

    def describe(self) -> str:
        return (f"{self.seeds} studies × {self.trials} trials × {self.mc} tuning plants per "
                f"law, judged on {self.holdout} held-out plants")


DEFAULT_BUDGET = Budget()


def slug(name: str) -> str:
    return name.replace("/", "_")


def _dt_label(dt: float) -> str:
    return f"{dt * 1e3:g}ms"


# -- tasks (picklable: they run in worker processes or on Dask) ----------------------------------
@dataclass(frozen=True)
class StudyTask:
    """Replicate ``replicate`` of ``controller``'s study, stored at ``storage``, run until it
    holds ``trials`` finished trials."""

    scenario: Any
    controller: str
    replicate: int
    trials: int
    storage: str
    study_name: str
    kwargs: Mapping[str, Any] = field(default_factory=dict)


def run_study(task: StudyTask,
              progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Run a study task; its result (:class:`~cyltrack.sweep.tuning.StudyResult` as a dict)
    and its trials (number, value, feasible, tip, peak_ratio, tv_ratio, energy, diverged)."""
    study, base = tuning.tune_study(task.scenario, task.controller, trials=task.trials,
                                    until=True, replicate=task.replicate, storage=task.storage,
                                    study_name=task.study_name, progress=progress,
                                    **dict(task.kwargs))
    res = tuning.study_result(study, task.controller, base)
    rows = []
    for t in tuning._complete(study):
        a = t.user_attrs
        summ = a.get("summary", {})
        rows.append({"controller": task.controller, "replicate": task.replicate,
                     "number": t.number, "value": t.value, "feasible": bool(a["feasible"]),
                     **{k: summ.get(k, math.nan) for k in ("tip", "peak_ratio", "tv_ratio",
                                                           "energy", "diverged")},
                     **{f"params_{k}": v for k, v in t.params.items()}})
    return {"result": res.as_dict(), "trials": rows}


@dataclass(frozen=True)
class EvalTask:
    """``gains`` of ``controller`` on the held-out plants at control period ``dt`` and input
    delay ``delay``."""

    scenario: Any
    controller: str
    label: str
    gains: Mapping[str, Any]
    dt: float
    delay: int
    holdout: int
    seed: int
    kwargs: Mapping[str, Any] = field(default_factory=dict)


def run_eval(task: EvalTask) -> pd.DataFrame:
    """Run an evaluation task: :meth:`~cyltrack.sweep.tuning.Evaluation.to_frame`."""
    s = tuning.setup(task.scenario, task.controller, mc=1, seed=task.seed,
                     **dict(task.kwargs))
    items = tuning.draws(s.scenario, s.spec, tuning.holdout_seed(task.seed), task.holdout,
                         task.dt)
    ev = s.evaluate(task.gains, items, {"dt_control": task.dt, "delay_steps": task.delay})
    return ev.to_frame()


def eval_path(out: Path, task: EvalTask) -> Path:
    return out / "eval" / slug(task.controller) / (f"{task.label}@{_dt_label(task.dt)}"
                                                   f"-d{task.delay}.parquet")


# -- files ----------------------------------------------------------------------------------------
def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + f".tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def _prepare_out(out: Path, manifest: dict[str, Any]) -> None:
    path = out / "benchmark.json"
    if path.exists():
        old = json.loads(path.read_text())
        diff = [k for k in manifest if old.get(k) != manifest[k]]
        if diff:
            k = diff[0]
            raise ValueError(f"out: {out} holds a benchmark with other settings ({k}: "
                             f"{old.get(k)!r} there, {manifest[k]!r} now); use another --out "
                             f"or remove it")
    else:
        _write_atomic(path, json.dumps(manifest, indent=2))


def _count_complete(db: Path) -> int:
    """Finished trials in an Optuna SQLite file (0 if it cannot be read yet)."""
    if not db.exists():
        return 0
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1.0) as con:
            row = con.execute("SELECT COUNT(*) FROM trials WHERE state = 'COMPLETE'").fetchone()
        return int(row[0])
    except sqlite3.Error:
        return 0


def load_gains(path: str | Path) -> dict[str, dict[str, Any]]:
    """The ``[gains.<law>]`` tables of a ``gains.toml`` (or a scenario file) as override dicts
    for :func:`cyltrack.control.make` (per-joint values as tuples)."""
    with open(path, "rb") as fh:
        return _gain_tables(tomllib.load(fh))


def _gain_tables(data: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    return {name: {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()}
            for name, table in data.get("gains", {}).items()}


#: where the shipped tuned gains live, in the package: <id, / as _>.toml, .league.csv, .fronts.csv
SHIPPED = ("data", "gains")


def shipped_files(scenario: str) -> tuple[Path, Path, Path] | None:
    """The shipped ``gains.toml``, ``league.csv`` and ``fronts.csv`` of ``cyltrack benchmark``
    on a shipped scenario (an id; without ``@version`` the highest), or None if none are
    shipped."""
    from importlib.resources import files

    from cyltrack import scenarios

    base = Path(str(files("cyltrack").joinpath(*SHIPPED)))
    stem = slug(scenarios.get(scenario).id)
    paths = tuple(base / f"{stem}{ext}" for ext in (".toml", ".league.csv", ".fronts.csv"))
    return (paths[0], paths[1], paths[2]) if all(p.is_file() for p in paths) else None


def shipped_gains(scenario: str) -> dict[str, dict[str, Any]]:
    """The gains ``cyltrack benchmark`` kept on a shipped scenario and shipped with cyltrack
    (``cyltrack/data/gains/<id, / as _>.toml``, its provenance in the file's comments), as
    :func:`load_gains` reads them: ``control.make(name, **shipped_gains(id)[name])``. An id
    without ``@version`` is the highest shipped version; {} where none are shipped."""
    paths = shipped_files(scenario)
    return {} if paths is None else load_gains(paths[0])


# -- the result -----------------------------------------------------------------------------------
@dataclass
class BenchmarkResult:
    """What :func:`benchmark` returns (and writes): the league, the sampled-data table, the
    kept gains, every study's result, the evaluations by (law, label, dt, delay)."""

    league: pd.DataFrame
    robustness: pd.DataFrame | None
    gains: dict[str, dict[str, Any]]
    studies: dict[str, list[tuning.StudyResult]]
    evaluations: dict[tuple[str, str, float, int], tuning.Evaluation]
    reference: str
    budget: Budget
    limits: tuning.Limits
    out: Path


def _ci(k: int, n: int) -> str:
    from cyltrack.stats import clopper_pearson

    lo, hi = clopper_pearson(k, n)
    return f"[{lo:.2f}, {hi:.2f}]"


def _mean(ev: tuning.Evaluation) -> float:
    ok = ~ev.diverged & np.isfinite(ev.value)
    return float(np.mean(ev.value[ok])) if ok.any() else math.nan


def _worst(x: np.ndarray, bound: Sequence[float], ok: np.ndarray) -> float:
    if not ok.any():
        return math.nan
    return float(np.max(x[ok] / np.asarray(bound)))


def _league(names: Sequence[str], chosen: Mapping[str, tuning.StudyResult],
            labels: Mapping[str, str], kept: Mapping[str, str | None],
            studies: Mapping[str, list[tuning.StudyResult]],
            evs: Mapping[tuple[str, str, float, int], tuning.Evaluation],
            nominal: tuple[float, int],
            limits: tuning.Limits, reference: str | None, resolution: float,
            grid: Sequence[tuple[float, int]]) -> tuple[pd.DataFrame, str]:
    import pandas as pd

    from cyltrack.stats import verdict

    dt0, d0 = nominal
    tuned = {n: evs[(n, labels[n], dt0, d0)] for n in names}
    if reference is None:
        good = [n for n in names if kept[n] is not None and not tuned[n].diverged.any()
                and math.isfinite(_mean(tuned[n]))]
        pool = good or [n for n in names if math.isfinite(_mean(tuned[n]))] or list(names)
        reference = min(pool, key=lambda n: (_mean(tuned[n]) if math.isfinite(_mean(tuned[n]))
                                             else math.inf, n))
    ref = tuned[reference]
    rows = []
    for n in names:
        ev = tuned[n]
        N = len(ev)
        ok = ~ev.diverged
        k_div = int(ev.diverged.sum())
        k_ok = int(ev.rollout_feasible(limits).sum())
        r = None if n == reference else tuning.paired(ref, ev)
        reps = [_mean(evs[(n, f"r{s.replicate}", dt0, d0)]) for s in studies[n]]
        dflt = evs[(n, "defaults", dt0, d0)]
        dflt_better = chosen[n].defaults_better or (
            dflt.feasible(limits) and (not ev.feasible(limits) or dflt.score() < ev.score()))
        worst, worst_at, div_at = 1.0, "", 0
        for dt, d in grid:
            if (dt, d) == nominal or (n, labels[n], dt, d) not in evs:
                continue
            c = evs[(n, labels[n], dt, d)]
            div_at += int(c.diverged.any())
            both = ok & ~c.diverged
            if both.any():
                x = float(np.mean(c.value[both]) / np.mean(ev.value[both]))
                if x > worst:
                    worst, worst_at = x, f"{_dt_label(dt)}, {d} delay"
        rows.append({
            "controller": n,
            "kept": kept[n] or "none",
            "tuned_feasible": chosen[n].feasible,
            "J_tuning": chosen[n].value,
            "heldout_mean": _mean(ev),
            "ratio": 1.0 if r is None else r.ratio,
            "ci_low": math.nan if r is None else r.ci_low,
            "ci_high": math.nan if r is None else r.ci_high,
            "verdict": "reference" if n == reference else (
                "no pairs" if r is None else verdict(r, resolution)),
            "diverged": f"{k_div}/{N}", "diverged_ci": _ci(k_div, N),
            "within_bounds": f"{k_ok}/{N}", "within_bounds_ci": _ci(k_ok, N),
            "peak_ratio": _worst(ev.peak, limits.tau_ref or limits.tau_max, ok),
            "tv_ratio": _worst(ev.chattering, limits.tv_ref or limits.tv_max, ok),
            **{f"rmse_{j + 1}": float(np.mean(ev.error[ok, j])) if ok.any() else math.nan
               for j in range(3)},
            "replicates_min": float(np.nanmin(reps)) if np.isfinite(reps).any() else math.nan,
            "replicates_max": float(np.nanmax(reps)) if np.isfinite(reps).any() else math.nan,
            "defaults_mean": _mean(dflt),
            "defaults_feasible": chosen[n].defaults_feasible,
            "defaults_better": bool(dflt_better),
            "sampled_worst": worst if grid else math.nan,
            "sampled_worst_at": worst_at,
            "sampled_diverged": div_at,
        })
    df = pd.DataFrame(rows)
    key = df["heldout_mean"].where(np.isfinite(df["heldout_mean"]), np.inf)
    df = df.assign(_k=key).sort_values(["_k", "controller"]).drop(columns="_k")
    return df.reset_index(drop=True), reference


def _robustness(names: Sequence[str], labels: Mapping[str, str],
                evs: Mapping[tuple[str, str, float, int], tuning.Evaluation],
                grid: Sequence[tuple[float, int]], nominal: tuple[float, int],
                limits: tuning.Limits, resolution: float) -> pd.DataFrame:
    import pandas as pd

    from cyltrack.stats import verdict

    rows = []
    for dt, d in grid:
        here = {n: evs[(n, labels[n], dt, d)] for n in names}
        means = {n: _mean(e) for n, e in here.items()}
        finite = [n for n in names if math.isfinite(means[n]) and not here[n].diverged.any()]
        best = min(finite or names, key=lambda n: (means[n] if math.isfinite(means[n])
                                                   else math.inf, n))
        for n in names:
            ev = here[n]
            base = evs[(n, labels[n], *nominal)]
            own = tuning.paired(base, ev)
            vs = None if n == best else tuning.paired(here[best], ev)
            ok = ~ev.diverged
            N = len(ev)
            rows.append({
                "dt_ms": dt * 1e3, "delay": d, "controller": n, "mean": means[n],
                "vs_nominal": own.ratio if own else math.nan,
                "vs_nominal_ci": f"[{own.ci_low:.3g}, {own.ci_high:.3g}]" if own else "",
                "best_here": best, "vs_best": 1.0 if n == best else (vs.ratio if vs
                                                                     else math.nan),
                "vs_best_ci": f"[{vs.ci_low:.3g}, {vs.ci_high:.3g}]" if vs else "",
                "verdict": "best" if n == best else (verdict(vs, resolution) if vs
                                                     else "no pairs"),
                "diverged": f"{int(ev.diverged.sum())}/{N}",
                "within_bounds": f"{int(ev.rollout_feasible(limits).sum())}/{N}",
                "peak_ratio": _worst(ev.peak, limits.tau_ref or limits.tau_max, ok),
                "tv_ratio": _worst(ev.chattering, limits.tv_ref or limits.tv_max, ok)})
    return pd.DataFrame(rows)


def _markdown(df: pd.DataFrame, floats: Mapping[str, str]) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        cells = []
        for c in cols:
            x = r[c]
            if isinstance(x, float | np.floating):
                cells.append("" if math.isnan(x) else format(x, floats.get(c, ".4g")))
            else:
                cells.append(str(x))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _gains_toml(sc: Any, names: Sequence[str], chosen: Mapping[str, tuning.StudyResult],
                studies: Mapping[str, list[tuning.StudyResult]],
                kept: Mapping[str, str | None], gains: Mapping[str, dict[str, Any]],
                manifest: Mapping[str, Any]) -> str:
    b = manifest["budget"]
    head = [f"cyltrack benchmark {sc.id}: the gains kept for each law (cyltrack "
            f"{manifest['version']})",
            f"budget: {b['seeds']} studies x {b['trials']} trials x {b['mc']} tuning plants "
            f"per law (tuning root seed {manifest['seed']}, replicates 0..{b['seeds'] - 1}), "
            f"judged on {b['holdout']} held-out plants",
            f"objective: {manifest['objective']} over {manifest['window']} s; constraints: "
            f"peak |tau_cmd| <= {manifest['limits']['tau_max']} from t = "
            f"{manifest['limits']['peak_from']} s on, chattering <= "
            f"{[round(x, 6) for x in manifest['limits']['tv_max']]}, no divergence"
            + (", joint limits" if manifest['limits']['joint_limits'] else ""),
            "each table is a set that met every constraint on the tuning and the held-out "
            "plants; a law without a table had none",
            "paste the [gains.*] tables into a scenario file, or "
            "cyltrack.sweep.benchmark.load_gains(path)"]
    parts = ["\n".join(f"# {h}" for h in head) + "\n"]
    for n in names:
        r, k = chosen[n], kept[n]
        if k is None:
            parts.append(f"# {n}: none kept. No replicate's result nor the defaults met every "
                         f"constraint on the held-out plants (the tuning plants' best: "
                         f"replicate {r.replicate}, trial {r.number}, J = {r.value!r}, "
                         + ("feasible there" if r.feasible else "infeasible there") + ")\n")
            continue
        if k == "defaults":
            note = ("the defaults (with the scenario's overrides): no replicate's feasible "
                    "result met every constraint on the held-out plants")
        else:
            r = next(x for x in studies[n] if f"r{x.replicate}" == k)
            note = (f"replicate {r.replicate}, trial {r.number} of {r.trials}: J = {r.value!r} "
                    f"on the tuning plants; feasible on the tuning and the held-out plants"
                    + ("; the defaults score better" if r.defaults_better else ""))
        parts.append(tuning.toml_snippet(n, gains[n], note))
    return "\n".join(parts)


def _pareto(points: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated rows of (x, y) points (both minimised), sorted by x."""
    order = np.lexsort((points[:, 1], points[:, 0]))
    keep, best = [], math.inf
    for i in order:
        if points[i, 1] < best:
            keep.append(i)
            best = points[i, 1]
    return np.asarray(keep, dtype=int)


#: the Pareto axes: (fronts' axis name, trials' column)
FRONT_AXES = (("chattering", "tv_ratio"), ("energy", "energy"))


def fronts(trials: pd.DataFrame) -> pd.DataFrame:
    """Each law's non-dominated trials (tuning plants, all replicates, no rollout diverged), for
    each of :data:`FRONT_AXES`: rows ``controller, axis, x, y`` (x the chattering or energy
    fraction, y the objective), sorted by x (``fronts.csv``)."""
    import pandas as pd

    ok = trials[(trials["diverged"] == 0) & np.isfinite(trials["value"])
                & np.isfinite(trials["tv_ratio"]) & np.isfinite(trials["energy"])]
    rows = []
    for axis, col in FRONT_AXES:
        for n, g in ok.groupby("controller", sort=False):
            pts = g[[col, "value"]].to_numpy(dtype=float)
            pts = pts[(pts[:, 0] > 0) & (pts[:, 1] > 0)]
            rows += [{"controller": n, "axis": axis, "x": x, "y": y}
                     for x, y in (pts[_pareto(pts)] if pts.size else [])]
    return pd.DataFrame(rows, columns=["controller", "axis", "x", "y"])


def plot_fronts(trials: pd.DataFrame, chosen: Mapping[str, tuning.StudyResult], out: Path,
                unit: str) -> list[Path]:
    """figures/pareto_chattering.png and pareto_energy.png: each law's non-dominated trials
    (tuning plants, all replicates, rollouts that did not diverge) as a step line, its kept set
    as a marker (``chosen``: the kept replicates' results; a law that kept the defaults or
    nothing has no marker); the chattering bound as a dashed line at 1."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    paths = []
    ok = trials[(trials["diverged"] == 0) & np.isfinite(trials["value"])
                & np.isfinite(trials["tv_ratio"]) & np.isfinite(trials["energy"])]
    for col, fname, xlabel in (
            ("tv_ratio", "pareto_chattering.png",
             "chattering / bound (max over joints and plants; unbounded: the plant's "
             "2π f_b τ_max)"),
            ("energy", "pareto_energy.png",
             "energy / full-scale energy, (1/3) Σⱼ ∫τⱼ² dt / (τ_max,j² T)")):
        fig, ax = plt.subplots(figsize=(7.5, 5.0), constrained_layout=True)
        for n, g in ok.groupby("controller", sort=False):
            pts = g[[col, "value"]].to_numpy(dtype=float)
            pts = pts[(pts[:, 0] > 0) & (pts[:, 1] > 0)]
            if not pts.size:
                continue
            front = pts[_pareto(pts)]
            (line,) = ax.step(front[:, 0], front[:, 1], where="post", label=str(n))
            ax.scatter(pts[:, 0], pts[:, 1], s=4, alpha=0.2, color=line.get_color())
            c = chosen.get(str(n))
            if c is not None and c.summary.get(col) is not None:
                ax.scatter([c.summary[col]], [c.value], marker="*", s=90,
                           color=line.get_color(), edgecolors="black", linewidths=0.5,
                           zorder=3)
        if col == "tv_ratio":
            ax.axvline(1.0, color="grey", ls="--", lw=1)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(f"objective on the tuning plants [{unit}]")
        ax.set_title("non-dominated trials per law (★: the kept set)")
        ax.legend(fontsize=7, ncol=2)
        path = out / fname
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)
    return paths


# -- the protocol ---------------------------------------------------------------------------------
def benchmark(scenario: Any, *, controllers: Sequence[str] | None = None,
              budget: Budget = DEFAULT_BUDGET, objective: str = "tip_rmse",
              constraints: tuning.Constraints | None = None,
              vary: str | Mapping[str, Any] | VarySpec | None = None, seed: int = 0,
              duration: float | None = None, robustness: bool = True,
              reference: str | None = None, out: str | Path = "cyltrack-out/benchmark",
              workers: int | None = None, scheduler: str | None = None, client: Any = None,
              connect_timeout: float = 5.0, plots: bool = True,
              progress: Callable[[str, str, int, int], None] | None = None,
              **options: Any) -> BenchmarkResult:
    """Run the module docstring's protocol on ``scenario`` and write its files under ``out``.

    ``controllers`` default to every law of :data:`~cyltrack.sweep.tuning.SEARCH_SPACES`.
    ``progress(kind, key, done, total)`` is called with kind ``"trials"`` (key: the law; done
    and total finished trials over its studies) and ``"evaluations"`` (key ``""``). Executor:
    ``client`` or ``scheduler`` (Dask), else ``workers`` local processes (default: one per
    core; 1: this process). Other keyword arguments go to every rollout
    (:func:`cyltrack.simulate_batch`). Running again with the same settings and ``out``
    resumes; the results equal an uninterrupted run's.
    """
    import pandas as pd

    import cyltrack

    if not isinstance(budget, Budget):
        raise ValueError(f"budget: expected a benchmark.Budget, got {type(budget).__name__}")
    sc = mc_mod.resolve_scenario(scenario)
    if controllers is None:
        controllers = list(tuning.SEARCH_SPACES)
    names = [controllers] if isinstance(controllers, str) else list(controllers)
    if not names:
        raise ValueError("controllers: need at least one controller name")
    if len(set(names)) != len(names):
        raise ValueError(f"controllers: names repeat in {names}")
    if reference is not None and reference not in names:
        raise ValueError(f"reference: {reference!r} is not among the controllers {names}")
    kwargs: dict[str, Any] = {"objective": objective, "mc": budget.mc, "vary": vary,
                              "seed": int(seed), "duration": duration,
                              "constraints": constraints, **options}
    setups = {n: tuning.setup(sc, n, **kwargs) for n in names}  # validates everything
    s0 = setups[names[0]]
    if scheduler is None and client is None and workers is None:
        scheduler = os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    if scheduler is not None:
        from cyltrack.sweep import executors as ex

        scheduler = ex.check_scheduler_address(scheduler)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise ValueError(f"workers: must be an integer >= 1, got {workers!r}")
    if sum(x is not None for x in (workers, scheduler, client)) > 1:
        raise ValueError("workers: give at most one of workers, scheduler and client")
    dt0 = float({**dict(sc.run_kwargs()), **options}.get("dt_control", 1e-3))
    d0 = int(options.get("delay_steps", 0))
    nominal = (dt0, d0)
    grid = [(dt, d) for dt in DT_GRID for d in DELAY_GRID] if robustness else []
    for dt, _ in grid:
        steps = s0.duration / dt
        if abs(steps - round(steps)) > 1e-6 * steps:
            raise ValueError(f"robustness: the run of {s0.duration} s is not a whole number "
                             f"of {dt} s control periods; pass robustness=False")
    out_dir = Path(out).resolve()
    manifest = {"scenario": sc.id,
                "scenario_sha256": hashlib.sha256(repr(sc).encode()).hexdigest(),
                "version": cyltrack.__version__,
                "budget": {"trials": budget.trials, "mc": budget.mc, "seeds": budget.seeds,
                           "holdout": budget.holdout},
                "objective": objective, "window": list(s0.window), "duration": s0.duration,
                "limits": s0.limits.as_dict(), "vary": s0.spec.as_dict(), "seed": int(seed),
                "holdout_seed": str(tuning.holdout_seed(int(seed))),
                "options": repr(sorted(options.items()))}
    _prepare_out(out_dir, manifest)

    n_workers = workers if workers is not None else (os.cpu_count() or 1)
    executor = (mc_mod.make_executor(None, scheduler, client, float(connect_timeout))
                if scheduler is not None or client is not None else
                mc_mod.make_executor(n_workers, None, None, 5.0) if n_workers > 1 else
                mc_mod.make_executor(None, None, None, 5.0))
    local = executor.name == "local"
    results: dict[str, list[tuning.StudyResult]] = {}
    try:
        executor.check_workers(names)
        studies = _run_studies(sc, names, budget, kwargs, out_dir, executor, local, progress)
        results = {n: studies[n][0] for n in names}
        chosen = {n: tuning.choose(results[n]) for n in names}
        ekw = {k: v for k, v in kwargs.items() if k not in ("mc", "seed")}
        first = [EvalTask(sc, n, label, g, *nominal, budget.holdout, int(seed), ekw)
                 for n in names
                 for label, g in [*((f"r{r.replicate}", r.gains) for r in results[n]),
                                  ("defaults", setups[n].base)]]
        n_grid = len(names) * sum((dt, d) != nominal for dt, d in grid)
        evs = _run_evals(first, out_dir, executor, setups[names[0]], progress, n_grid)
        kept = {n: tuning.kept(results[n], {lab: e for (m, lab, dt, d), e in evs.items()
                                            if m == n and (dt, d) == nominal}, s0.limits)
                for n in names}
        labels = {n: kept[n] or f"r{chosen[n].replicate}" for n in names}
        gains = {n: dict(setups[n].base) if labels[n] == "defaults" else
                 next(r.gains for r in results[n] if f"r{r.replicate}" == labels[n])
                 for n in names}
        second = [EvalTask(sc, n, labels[n], gains[n], dt, d, budget.holdout, int(seed), ekw)
                  for n in names for dt, d in grid if (dt, d) != nominal]
        evs.update(_run_evals(second, out_dir, executor, setups[names[0]], progress, 0,
                              len(first)))
    except ClusterLostError as exc:
        raise ClusterLostError(f"{exc}; the finished trials and evaluations are kept in "
                               f"{out_dir}: run the same benchmark with the same out again to "
                               f"resume") from None
    finally:
        executor.close()

    resolution = float(getattr(sc, "metrics_atol", 0.0) or 0.0)
    league, ref = _league(names, chosen, labels, kept, results, evs, nominal, s0.limits,
                          reference, resolution, grid)
    rob = (_robustness(names, labels, evs, grid, nominal, s0.limits, resolution)
           if grid else None)
    trials = pd.DataFrame([row for n in names for row in studies[n][1]])
    league.to_csv(out_dir / "league.csv", index=False)
    unit = "m" if objective == "tip_rmse" else "SI"
    head = (f"# {sc.id}: league ({budget.describe()}; objective {objective} [{unit}] over "
            f"{list(s0.window)} s; reference {ref})\n\n")
    _write_atomic(out_dir / "league.md", head + _markdown(league, {}))
    if rob is not None:
        rob.to_csv(out_dir / "robustness.csv", index=False)
        _write_atomic(out_dir / "robustness.md",
                      f"# {sc.id}: the kept gains at other control periods and delays\n\n"
                      + _markdown(rob, {"dt_ms": "g"}))
    trials.to_csv(out_dir / "trials.csv", index=False)
    fronts(trials).to_csv(out_dir / "fronts.csv", index=False)
    _write_atomic(out_dir / "gains.toml", _gains_toml(sc, names, chosen, results, kept, gains,
                                                      manifest))
    if plots:
        marks = {n: r for n in names for r in results[n] if f"r{r.replicate}" == kept[n]}
        plot_fronts(trials, marks, out_dir / "figures", unit)
    return BenchmarkResult(league=league, robustness=rob,
                           gains={n: gains[n] for n in names if kept[n] is not None},
                           studies=results,
                           evaluations=evs, reference=ref, budget=budget, limits=s0.limits,
                           out=out_dir)


def _run_studies(sc: Any, names: Sequence[str], budget: Budget, kwargs: Mapping[str, Any],
                 out: Path, executor: Any, local: bool,
                 progress: Callable[[str, str, int, int], None] | None,
                 ) -> dict[str, tuple[list[tuning.StudyResult], list[dict[str, Any]]]]:
    tasks, done_json = [], {}
    for n in names:
        for k in range(budget.seeds):
            db = out / "studies" / slug(n) / f"r{k}.db"
            js = db.with_suffix(".json")
            if js.exists():
                done_json[(n, k)] = json.loads(js.read_text())
                continue
            db.parent.mkdir(parents=True, exist_ok=True)
            tasks.append(StudyTask(sc, n, k, budget.trials, f"sqlite:///{db}",
                                   f"{sc.id}:{n}:r{k}", dict(kwargs)))
    tasks.sort(key=lambda t: -TRIAL_COST.get(t.controller, 1.0))
    total = budget.trials * budget.seeds

    def counts(n: str) -> int:
        return sum(budget.trials if (n, k) in done_json else
                   _count_complete(out / "studies" / slug(n) / f"r{k}.db")
                   for k in range(budget.seeds))

    if progress is not None:
        for n in names:
            progress("trials", n, counts(n), total)
    stop = threading.Event()
    poller = None
    if progress is not None and not local:
        def poll() -> None:
            while not stop.wait(2.0):
                for n in names:
                    progress("trials", n, counts(n), total)

        poller = threading.Thread(target=poll, daemon=True)
        poller.start()

    def fn(task: StudyTask) -> dict[str, Any]:
        hook = None
        if progress is not None:
            def hook(_done: int, _target: int) -> None:
                progress("trials", task.controller, counts(task.controller), total)
        return run_study(task, hook)

    try:
        for task, res in executor.map(fn if local else run_study, tasks):
            db = out / "studies" / slug(task.controller) / f"r{task.replicate}.db"
            _write_atomic(db.with_suffix(".json"), json.dumps(res, indent=1))
            done_json[(task.controller, task.replicate)] = res
            if progress is not None:
                progress("trials", task.controller, counts(task.controller), total)
    finally:
        stop.set()
        if poller is not None:
            poller.join()
    out_map: dict[str, tuple[list[tuning.StudyResult], list[dict[str, Any]]]] = {}
    for n in names:
        res = [done_json[(n, k)] for k in range(budget.seeds)]
        out_map[n] = ([tuning.StudyResult.from_dict(r["result"]) for r in res],
                      [row for r in res for row in r["trials"]])
    return out_map


def _run_evals(tasks: Sequence[EvalTask], out: Path, executor: Any, s0: tuning.Setup,
               progress: Callable[[str, str, int, int], None] | None, later: int = 0,
               before: int = 0) -> dict[tuple[str, str, float, int], tuning.Evaluation]:
    """Run (or read back from ``eval/``) the evaluation ``tasks``; ``before`` evaluations were
    done in an earlier phase and ``later`` are to come (the progress hook's counts)."""
    import pandas as pd

    frames: dict[tuple[str, str, float, int], pd.DataFrame] = {}
    todo = []
    for t in tasks:
        path = eval_path(out, t)
        if path.exists():
            frames[(t.controller, t.label, t.dt, t.delay)] = pd.read_parquet(path)
        else:
            todo.append(t)
    # the fine control periods cost most: start them first
    todo.sort(key=lambda t: -TRIAL_COST.get(t.controller, 1.0) / t.dt)
    total = before + len(tasks) + later
    if progress is not None:
        progress("evaluations", "", before + len(frames), total)
    for t, df in executor.map(run_eval, todo):
        path = eval_path(out, t)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        df.to_parquet(tmp, index=False)
        os.replace(tmp, path)
        frames[(t.controller, t.label, t.dt, t.delay)] = df
        if progress is not None:
            progress("evaluations", "", before + len(frames), total)
    return {k: tuning.Evaluation.from_frame(df, s0.objective, s0.duration)
            for k, df in frames.items()}


__all__ = ["DEFAULT_BUDGET", "DELAY_GRID", "DT_GRID", "BenchmarkResult", "Budget", "EvalTask",
           "StudyTask", "benchmark", "fronts", "load_gains", "plot_fronts", "run_eval", "run_study",
           "shipped_files", "shipped_gains"]
