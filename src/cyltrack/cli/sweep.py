"""``cyltrack sweep``, ``cyltrack tune`` and ``cyltrack benchmark``: Monte Carlo robustness,
constrained gain tuning, and the equal-budget league of every law.

``sweep`` writes, under ``--out``: sweep.json, chunks/, rollouts.parquet, rollouts.csv,
summary.csv (see :mod:`cyltrack.sweep.montecarlo`) and figures/rmse_cdf.png,
figures/distributions.png. ``tune`` runs constrained studies (:mod:`cyltrack.sweep.tuning`),
judges the result on held-out plants, says when the defaults beat it, and prints the kept gains
as a TOML table for a scenario file. ``benchmark`` writes the files of
:mod:`cyltrack.sweep.benchmark`. Exit codes (:data:`cyltrack.cli.app.EXIT_CODES`): 0 ok
(diverged rollouts are results), 2 bad input (an --out that cannot be written too), 3 failed
while running, 75 the Dask cluster was lost mid-run (EX_TEMPFAIL of sysexits.h: retry later),
130 interrupted (in both cases a sweep keeps its finished chunks, a tune its finished trials,
the running one marked failed, a benchmark its studies and evaluations; run the same command
again to resume).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape

from cyltrack.cli import tables as cli_tables
from cyltrack.cli.app import (
    CLUSTER_LOST,
    INTERRUPTED,
    OUT,
    app,
    console,
    controller_names,
    controllers_option,
    error,
    writable,
)
from cyltrack.sweep.executors import ClusterLostError


def _bad(msg: str) -> typer.Exit:
    return error(msg)


def _lost(exc: Exception) -> typer.Exit:
    return error(str(exc), CLUSTER_LOST, "cluster lost")


@app.command()
def sweep(
    scenario: Annotated[str, typer.Argument(help="scenario id (see `cyltrack scenarios`)")],
    n: Annotated[int, typer.Option("--n", help="rollouts per controller")] = 100,
    controllers: Annotated[list[str] | None, controllers_option(
        "the scenario's, else asmc-nn,smc,fsmc")] = None,
    vary: Annotated[str | None, typer.Option(
        help="what to randomize, e.g. 'mass=0.3,payload=0:2,viscous=0:50,dist=0.5:1.5' "
             "(keys: mass inertia payload viscous coulomb dist onset noise_q noise_qd); "
             "overrides the scenario's [vary] key by key")] = None,
    seed: Annotated[int, typer.Option(help="root seed of every rollout's draws")] = 0,
    workers: Annotated[int | None, typer.Option(
        help="local worker processes (default: this process, every core)")] = None,
    scheduler: Annotated[str | None, typer.Option(
        help="Dask scheduler address tcp://HOST:PORT (default: $DASK_SCHEDULER_ADDRESS)")
    ] = None,
    out: Annotated[Path | None, typer.Option(
        help=f"output directory (default {OUT}/sweep/<scenario>)")] = None,
    resume: Annotated[bool, typer.Option(
        help="require a sweep to resume in --out (re-running resumes anyway)")] = False,
    chunk: Annotated[int, typer.Option(help="rollouts per chunk (one task, one file)")] = 250,
    duration: Annotated[float | None, typer.Option(
        help="override the scenario's duration, s")] = None,
    connect_timeout: Annotated[float, typer.Option(help="seconds to reach --scheduler")] = 5.0,
    plots: Annotated[bool, typer.Option(help="write figures/")] = True,
) -> None:
    """N randomized rollouts per controller: per-rollout metrics, a summary, plots."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    from cyltrack import sweep as sw

    out_dir = out if out is not None else Path(OUT) / "sweep" / scenario.replace("/", "_")
    writable("out", out_dir)
    with Progress("[progress.description]{task.description}", BarColumn(),
                  MofNCompleteColumn(), TimeRemainingColumn(), console=console) as bar:
        task = bar.add_task(f"rollouts (chunks of {chunk})", total=None)

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        try:
            df = sw.run(scenario, n, controllers=controller_names(controllers), vary=vary,
                        seed=seed,
                        workers=workers, scheduler=scheduler, out=out_dir, resume=resume,
                        chunk=chunk, duration=duration, connect_timeout=connect_timeout,
                        progress=progress,
                        notify=_notify)
        except ValueError as exc:
            raise _bad(str(exc)) from None
        except ClusterLostError as exc:
            bar.stop()
            raise _lost(exc) from None
        except KeyboardInterrupt:
            bar.stop()
            kept = len(list((out_dir / "chunks").glob("*/*.parquet")))
            raise error(f"{kept} finished chunk(s) kept in {out_dir}; run the same command "
                        f"again to resume", INTERRUPTED, "interrupted") from None
    summary = sw.summarize(df)
    console.print(cli_tables.sweep_table(f"{scenario}: {n} rollouts per controller", summary))
    if plots:
        from cyltrack.report.sweep import plot_sweep

        plot_sweep(df, out_dir / "figures")
    console.print(f"wrote {out_dir}/rollouts.parquet, rollouts.csv, summary.csv"
                  + (", figures/" if plots else ""), markup=False)


def _bounds(name: str, text: str | None) -> float | tuple[float, ...] | None:
    """'100', '100,1000,300' or 'inf' → a number or three (the CLI form of a per-joint bound)."""
    if text is None:
        return None
    try:
        vals = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise _bad(f"{name}: expected a number or three comma-separated numbers (inf: no "
                   f"bound), got {text!r}") from None
    if len(vals) not in (1, 3):
        raise _bad(f"{name}: expected one number or one per joint (3), got {text!r}")
    return vals[0] if len(vals) == 1 else vals


def _constraints(tau_max: str | None, tv_max: str | None, bandwidth: float,
                 peak_from: float | None) -> Any:
    from cyltrack.sweep import tuning

    try:
        return tuning.Constraints(tau_max=_bounds("tau-max", tau_max),
                                  tv_max=_bounds("tv-max", tv_max), bandwidth=bandwidth,
                                  peak_from=peak_from)
    except ValueError as exc:
        raise _bad(str(exc)) from None


def _notify(message: str) -> None:
    console.print(f"[yellow]note:[/yellow] {escape(message)}", highlight=False, soft_wrap=True)


def _worst_constraint(values: tuple[float, ...]) -> str:
    from cyltrack.sweep import tuning

    k = max(range(len(values)), key=lambda i: values[i])
    return f"{tuning.CONSTRAINT_NAMES[k]} = {values[k]:.3g}"


TAU_HELP = ("peak |tau_cmd| bound per joint, N·m,N,N: one number or three, inf: none "
            "(default: the plant's tau_max)")
TV_HELP = ("chattering bound (total variation of tau per second) per joint: one number or "
           "three (default: 2π·bandwidth·tau_max)")
PEAK_FROM_HELP = ("s: the peak bound holds from this time on (default: the scenario's "
                  "[tuning] peak_from, else 0, the whole run); an arm started at rest on a "
                  "moving reference peaks at t = 0, where no gain set can stay under the bound")


@app.command()
def tune(
    scenario: Annotated[str, typer.Argument(help="scenario id (see `cyltrack scenarios`)")],
    controller: Annotated[list[str], typer.Option(
        "--controllers", "--controller", "-c",
        help="the controller to tune (one name: a built-in, a registered name or "
             "module:Class)")],
    trials: Annotated[int, typer.Option(help="trials to add to each study")] = 20,
    objective: Annotated[str, typer.Option(
        help="windowed tracking error: tip_rmse (m), or rmse, iae, ise, itae summed over "
             "the joints")] = "tip_rmse",
    mc: Annotated[int, typer.Option(help="tuning plants (Monte Carlo rollouts) per trial")] = 8,
    seeds: Annotated[int, typer.Option(help="independent studies (the spread is reported)")
    ] = 3,
    holdout: Annotated[int, typer.Option(help="held-out plants the result is judged on")] = 32,
    tau_max: Annotated[str | None, typer.Option(help=TAU_HELP)] = None,
    tv_max: Annotated[str | None, typer.Option(help=TV_HELP)] = None,
    peak_from: Annotated[float | None, typer.Option(help=PEAK_FROM_HELP)] = None,
    bandwidth: Annotated[float, typer.Option(
        help="actuator bandwidth f_b of the default chattering bound, Hz")] = 50.0,
    vary: Annotated[str | None, typer.Option(help="as for `cyltrack sweep`")] = None,
    seed: Annotated[int, typer.Option(help="root seed (tuning plants and samplers)")] = 0,
    duration: Annotated[float | None, typer.Option(help="override the duration, s")] = None,
    storage: Annotated[str | None, typer.Option(
        help="Optuna storage URL (default sqlite:///<out>/tune.db)")] = None,
    out: Annotated[Path, typer.Option(help="directory of the default storage")] = Path(OUT)
    / "tune",
) -> None:
    """Tune a law's gains under actuator constraints (constrained TPE), resumably; judge them
    on held-out plants; print the kept set as TOML."""
    from cyltrack.sweep import tuning

    names = controller_names(controller) or []
    if len(names) != 1:
        raise _bad(f"--controllers: tune takes one controller, got {len(names)}: "
                   + ", ".join(names))
    (controller_name,) = names
    cons = _constraints(tau_max, tv_max, bandwidth, peak_from)
    if storage is None:
        writable("out", out)
    where = storage or f"sqlite:///{out / 'tune.db'}"
    try:
        with console.status(escape(f"tuning {controller_name} on {scenario} ({seeds} × "
                                   f"{trials} trials, {mc} plants each; {holdout} held-out "
                                   f"plants)")):
            res = tuning.tune_seeds(scenario, controller_name, seeds=seeds, holdout=holdout,
                                    trials=trials, objective=objective, mc=mc, vary=vary,
                                    seed=seed, duration=duration, storage=storage, out=out,
                                    constraints=cons, notify=_notify)
    except ValueError as exc:
        raise _bad(str(exc)) from None
    except KeyboardInterrupt:
        raise error(f"the running trial is marked failed and every finished one is kept in "
                    f"{where}; run the same command again to resume", INTERRUPTED,
                    "interrupted") from None
    unit = "m" if objective == "tip_rmse" else "SI"
    c = res.chosen
    for r in res.studies:
        state = ("feasible" if r.feasible else
                 f"[red]INFEASIBLE[/red] (worst {_worst_constraint(r.constraints)})")
        console.print(f"study {escape(repr(r.study_name))}: {r.trials} trials; kept #{r.number}, "
                      f"J = {r.value:.5g} {unit}, {state}")
    dstate = ("feasible" if c.defaults_feasible else
              f"infeasible (worst {_worst_constraint(c.defaults_constraints)})")
    console.print(f"defaults on the same tuning plants: J = {c.defaults_value:.5g} {unit}, "
                  f"{dstate}")
    if res.heldout is not None and res.heldout_defaults is not None:
        from cyltrack.stats import verdict

        def mean(ev: tuning.Evaluation) -> str:
            ok = ~ev.diverged
            m = float(ev.value[ok].mean()) if ok.any() else float("nan")
            return f"{m:.5g} {unit} ({int(ev.diverged.sum())} diverged)"

        console.print(f"held-out ({len(res.heldout)} plants): kept set {mean(res.heldout)}; "
                      f"defaults {mean(res.heldout_defaults)}")
        spread = [float(e.value[~e.diverged].mean()) for e in res.heldout_replicates
                  if (~e.diverged).any()]
        if len(spread) > 1:
            console.print(f"  the {len(spread)} studies' results on the held-out plants: "
                          f"{min(spread):.5g} … {max(spread):.5g} {unit}")
        if res.ratio is not None:
            pr = res.ratio
            console.print(f"  defaults / kept = {pr.ratio:.4g} [{pr.ci_low:.4g}, "
                          f"{pr.ci_high:.4g}] (95 % BCa, {pr.n} pairs): kept set lower: "
                          f"{verdict(pr)}")
    if not c.feasible:
        console.print("[red]warning:[/red] no trial met every constraint; the least infeasible "
                      "set is printed. Widen the bounds or give more trials.")
    if res.defaults_better:
        console.print("[yellow]warning: the defaults beat the result[/yellow] (feasible and "
                      "no worse on the tuning or the held-out plants): keep the defaults, or "
                      "give more trials.")
    if res.kept is None or res.kept_gains is None:
        console.print("[red]no gain set is returned:[/red] neither a study's result nor the "
                      "defaults met every constraint on the held-out plants. Widen the bounds "
                      "(e.g. --peak-from), or give more trials or tuning plants.")
        return
    if res.kept == "defaults":
        note = "the defaults: no study's feasible result met every bound on the held-out plants"
    elif res.kept != f"r{c.replicate}":
        k = next(r for r in res.studies if f"r{r.replicate}" == res.kept)
        note = (f"study {k.study_name}, trial {k.number}, J = {k.value:.6g} {unit} "
                f"({objective}): the chosen study's result broke a bound on the held-out plants")
    else:
        note = (f"study {c.study_name}, trial {c.number}, J = {c.value:.6g} {unit} "
                f"({objective}), " + ("feasible" if c.feasible else "INFEASIBLE"))
    console.print(tuning.toml_snippet(
        controller_name, res.kept_gains,
        f"cyltrack tune {scenario} --controllers {controller_name}\n{note}; every bound met "
        f"on the "
        f"held-out plants"), markup=False, highlight=False, soft_wrap=True)


@app.command()
def benchmark(
    scenario: Annotated[str, typer.Argument(help="scenario id (see `cyltrack scenarios`)")],
    controllers: Annotated[list[str] | None, controllers_option(
        "every law with a search space")] = None,
    trials: Annotated[int | None, typer.Option(help="trials per study (default: the budget)")
    ] = None,
    mc: Annotated[int | None, typer.Option(help="tuning plants per trial")] = None,
    seeds: Annotated[int | None, typer.Option(help="independent studies per law")] = None,
    holdout: Annotated[int | None, typer.Option(help="held-out plants (paired, N >= 30)")
    ] = None,
    objective: Annotated[str, typer.Option(help="as for `cyltrack tune`")] = "tip_rmse",
    tau_max: Annotated[str | None, typer.Option(help=TAU_HELP)] = None,
    tv_max: Annotated[str | None, typer.Option(help=TV_HELP)] = None,
    peak_from: Annotated[float | None, typer.Option(help=PEAK_FROM_HELP)] = None,
    bandwidth: Annotated[float, typer.Option(
        help="actuator bandwidth f_b of the default chattering bound, Hz")] = 50.0,
    vary: Annotated[str | None, typer.Option(help="as for `cyltrack sweep`")] = None,
    seed: Annotated[int, typer.Option(help="root seed (tuning plants, samplers, held-out)")
    ] = 0,
    duration: Annotated[float | None, typer.Option(help="override the duration, s")] = None,
    robustness: Annotated[bool, typer.Option(
        help="the kept gains at dt = 1, 0.5, 0.1 ms and 0-2 periods of delay")] = True,
    reference: Annotated[str | None, typer.Option(
        help="law the ratios are taken against (default: the best feasible one)")] = None,
    workers: Annotated[int | None, typer.Option(
        help="local worker processes (default: one per core; 1: this process)")] = None,
    scheduler: Annotated[str | None, typer.Option(
        help="Dask scheduler address tcp://HOST:PORT (default: $DASK_SCHEDULER_ADDRESS); its "
             "workers must see --out")] = None,
    connect_timeout: Annotated[float, typer.Option(help="seconds to reach --scheduler")] = 5.0,
    out: Annotated[Path | None, typer.Option(
        help=f"output directory (default {OUT}/benchmark/<scenario>)")] = None,
    plots: Annotated[bool, typer.Option(help="write figures/")] = True,
) -> None:
    """Every law tuned with one budget, judged on the same held-out plants: the league with
    intervals, the Pareto fronts, the kept gains as TOML; resumable."""
    import time

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    from cyltrack.sweep import benchmark as bm

    d = bm.DEFAULT_BUDGET
    try:
        budget = bm.Budget(trials=d.trials if trials is None else trials,
                           mc=d.mc if mc is None else mc,
                           seeds=d.seeds if seeds is None else seeds,
                           holdout=d.holdout if holdout is None else holdout)
    except ValueError as exc:
        raise _bad(str(exc)) from None
    cons = _constraints(tau_max, tv_max, bandwidth, peak_from)
    out_dir = out if out is not None else Path(OUT) / "benchmark" / scenario.replace("/", "_")
    writable("out", out_dir)
    console.print(f"budget: {budget.describe()}"
                  + ("; sampled-data grid dt = 1, 0.5, 0.1 ms × delay 0, 1, 2" if robustness
                     else ""))
    t0 = time.perf_counter()
    with Progress("[progress.description]{task.description}", BarColumn(),
                  MofNCompleteColumn(), TimeElapsedColumn(), console=console) as bar:
        ids: dict[str, object] = {}

        def progress(kind: str, key: str, done: int, total: int) -> None:
            label = f"{key} trials" if kind == "trials" else "held-out evaluations"
            if label not in ids:
                ids[label] = bar.add_task(label, total=total)
            bar.update(ids[label], completed=done, total=total)  # type: ignore[arg-type]

        try:
            res = bm.benchmark(scenario, controllers=controller_names(controllers), budget=budget,
                               objective=objective, constraints=cons,
                               vary=vary, seed=seed, duration=duration, robustness=robustness,
                               reference=reference, out=out_dir, workers=workers,
                               scheduler=scheduler, connect_timeout=connect_timeout,
                               plots=plots, progress=progress)
        except ValueError as exc:
            raise _bad(str(exc)) from None
        except ClusterLostError as exc:
            bar.stop()
            raise _lost(exc) from None
        except KeyboardInterrupt:
            bar.stop()
            raise error(f"finished trials and evaluations are kept in {out_dir}; run the same "
                        f"command again to resume", INTERRUPTED, "interrupted") from None
    unit = "m" if objective == "tip_rmse" else "SI"
    for table in cli_tables.league_tables(f"{scenario}: {budget.describe()}", res.league,
                                          res.reference, unit):
        console.print(table)
    better = list(res.league.loc[res.league.defaults_better, "controller"])
    if better:
        console.print(f"[yellow]the defaults beat the tuned set for:[/yellow] "
                      f"{escape(', '.join(better))}")
    infeasible = list(res.league.loc[~res.league.tuned_feasible, "controller"])
    if infeasible:
        console.print(f"[red]no feasible gain set found for:[/red] {escape(', '.join(infeasible))}")
    none = list(res.league.loc[res.league.kept == "none", "controller"])
    if none:
        console.print(f"[red]no gain set kept (none met every bound on the held-out plants) "
                      f"for:[/red] {escape(', '.join(none))}")
    console.print(f"wrote {out_dir}/league.csv, league.md, trials.csv, gains.toml"
                  + (", robustness.csv, robustness.md" if robustness else "")
                  + (", figures/" if plots else "")
                  + f" in {time.perf_counter() - t0:.0f} s", markup=False)
