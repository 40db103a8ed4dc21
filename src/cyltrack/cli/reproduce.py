"""``cyltrack reproduce``, ``run``, ``scenarios``, ``audit``: the paper's scenarios end to end.

Both ``reproduce`` and ``run`` write into ``--out`` (default ``cyltrack-out``)::

    metrics.csv, metrics.md   a row per scenario × controller × joint (columns: report.tables)
    metrics_whole.csv         the same over the whole run (metrics.csv: the score window)
    margins.csv               each law's robustness condition per joint on each run
                              (cyltrack.margins): what the law brings, what the run needed
    claims.md, claims.csv     each claim of the paper per joint, judged on paired samples of the
                              scenario's uncertainty (report.tables.CLAIM_COLUMNS) with the
                              defaults and with the tuned gains shipped for the scenario
                              (cyltrack.sweep.benchmark.shipped_gains; claims.csv's gains
                              column), divergence rates, and the robustness conditions that did
                              not hold
    figures/<slug>_response.png, _error.png, _torque.png, _network_<controller>.png
    audit/                    audit.csv, audit.md, audit_printed_model.png, audit_printed_laws.png
    report.html               all of it on one self-contained page (interactive, opens offline)

where ``<slug>`` is the id with ``/`` → ``_`` and ``@`` → ``-v`` (``paper_constant-v1``).

Exit codes (:data:`cyltrack.cli.app.EXIT_CODES`): 0 ok; 1 a run diverged (every output is still
written); 2 bad input (unknown scenario or controller, an invalid scenario file: the message
names the file, key and constraint; an --out that cannot be written; nothing runs); 3 failed
while running (one line says why); 130 interrupted.
"""

from __future__ import annotations

import json
import sys
from importlib.resources import files
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
import typer
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

import cyltrack
from cyltrack import control
from cyltrack.cli import tables as cli_tables
from cyltrack.cli.app import (
    DEFAULT_CONTROLLERS,
    OUT,
    app,
    console,
    controller_names,
    controllers_option,
    error,
    writable,
)
from cyltrack.model.paper import PaperArm, paper_sinusoid
from cyltrack.sim import warmup
from cyltrack.sim.result import Result
from cyltrack.sim.simulate import Prepared, simulate

if TYPE_CHECKING:
    import pandas as pd

    from cyltrack.report import html, tables
    from cyltrack.report.figures import FigureSpec
    from cyltrack.scenarios import Scenario

# pandas, matplotlib (cyltrack.report), pydantic (cyltrack.scenarios) are imported inside the
# commands that use them: every `cyltrack ...` call imports this module to register its
# commands, and those imports cost about a second.

AUDIT_LAWS = ("smc-paper", "asmc-nn-paper", "smc", "asmc-nn")
AUDIT_DURATION = 5.0  # s: the printed law's error is reported after 5 s

Runs = dict[str, tuple["Scenario", dict[str, Result]]]


def _bad(msg: str) -> typer.Exit:
    return error(msg)


def _check_controllers(names: list[str]) -> None:
    for c in names:
        control.resolve(c)  # cyltrack's, registered, an entry point or module:Class


def _resolve(specs: list[str], duration: float | None,
             ctrls: list[str] | None = None,
             prepared: dict[str, dict[str, Prepared]] | None = None) -> list[Scenario]:
    """The scenarios, each checked as a run with ``ctrls`` (else its own list, else the
    defaults) would check it (``Scenario.check``): bad input is found before any work. With
    ``prepared``, the checked runs are kept there (scenario id → controller → run) for
    :func:`simulate_all`."""
    from cyltrack import scenarios
    out = []
    for s in specs:
        sc = scenarios.resolve(s)
        sc = sc.with_duration(duration) if duration is not None else sc
        runs = sc.check(ctrls or list(sc.controllers or DEFAULT_CONTROLLERS))
        if prepared is not None:
            prepared[sc.id] = runs
        out.append(sc)
    return out


def simulate_all(scs: list[Scenario], ctrls: list[str] | None,
                 prepared: dict[str, dict[str, Prepared]] | None = None) -> Runs:
    """Every scenario with every controller (``ctrls``, else the scenario's own list, else
    :data:`DEFAULT_CONTROLLERS`), with a rich progress bar; a run found in ``prepared`` (from
    :func:`_resolve`) is taken from there (and dropped from it) instead of prepared again."""
    jobs = [(sc, c) for sc in scs
            for c in (ctrls or list(sc.controllers or DEFAULT_CONTROLLERS))]
    runs: Runs = {}
    columns = (TextColumn("{task.description:<40}"), BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn())
    with Progress(*columns, console=console, transient=False) as progress:
        task = progress.add_task("simulating", total=len(jobs))
        for sc, name in jobs:
            progress.update(task, description=escape(f"{sc.id} · {name}"))
            res = sc.simulate(name, (prepared or {}).get(sc.id, {}).pop(name, None))
            runs.setdefault(sc.id, (sc, {}))[1][name] = res
            progress.advance(task)
        progress.update(task, description="simulated")
    return runs


def simulate_paired(runs: Runs, samples: int, seed: int,
                    tuned: dict[str, dict[str, dict[str, Any]]] | None = None,
                    ) -> dict[str, tuple[Scenario, Any]]:
    """Every scenario of ``runs`` with its controllers on ``samples`` paired draws of its
    uncertainty (:mod:`cyltrack.sweep.paired`): scenario id → (scenario, per-draw metrics).
    With ``tuned`` (scenario id → law → gains, :func:`tuned_sets`), only those scenarios and
    laws, each with its tuned gains, on the same draws."""
    from cyltrack.sweep import paired

    out: dict[str, tuple[Scenario, Any]] = {}
    columns = (TextColumn("{task.description:<40}"), BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn())
    what = "paired samples" if tuned is None else "paired samples, tuned gains"
    todo = [(sc_id, sc, list(results) if tuned is None else list(tuned[sc_id]))
            for sc_id, (sc, results) in runs.items() if tuned is None or sc_id in tuned]
    with Progress(*columns, console=console, transient=False) as progress:
        task = progress.add_task(what, total=len(todo))
        for sc_id, sc, names in todo:
            progress.update(task, description=escape(f"{sc_id} · {samples} {what}"))
            gains = {k: v for k, v in sc.gains.items() if k in names}
            if tuned is not None:
                gains.update(tuned[sc_id])
            batches = paired.paired_runs(sc, names, samples, seed=seed, gains=gains)
            out[sc_id] = (sc, paired.paired_metrics(sc, batches))
            progress.advance(task)
        progress.update(task, description=what)
    return out


def tuned_sets(runs: Runs) -> dict[str, dict[str, dict[str, Any]]]:
    """Scenario id → law → the tuned gains shipped for that scenario
    (:func:`cyltrack.sweep.benchmark.shipped_gains`), for the laws of ``runs`` that have one;
    scenarios without any (your own files, the physical ones) are left out."""
    from cyltrack import scenarios
    from cyltrack.sweep.benchmark import shipped_gains

    out = {}
    for sc_id, (_, results) in runs.items():
        if sc_id not in scenarios.SCENARIOS:
            continue
        sets = {k: v for k, v in shipped_gains(sc_id).items() if k in results}
        if sets:
            out[sc_id] = sets
    return out


def tuned_sections(runs: Runs) -> list[html.TunedSection]:
    """The report's part on the shipped tuned gains of each scenario of ``runs``: the league
    (held-out means with their intervals) and the Pareto fronts of the benchmark that kept
    them."""
    import pandas as pd

    from cyltrack import scenarios
    from cyltrack.report import figures, html
    from cyltrack.sweep.benchmark import shipped_files

    out = []
    for sc_id in runs:
        if sc_id not in scenarios.SCENARIOS:
            continue
        paths = shipped_files(sc_id)
        if paths is None:
            continue
        toml, league, fronts = paths
        head = [ln[2:] for ln in toml.read_text().splitlines() if ln.startswith("# ")][:4]
        out.append(html.TunedSection(sc_id, " ".join(head), pd.read_csv(league),
                                     figures.pareto_figure(sc_id, pd.read_csv(fronts))))
    return out


def scenario_figures(sc_id: str, results: dict[str, Result]) -> list[FigureSpec]:
    """The paper's figures (responses, errors) and ours (torques, each network) of a scenario."""
    from cyltrack.report import figures
    specs = [figures.response_figure(sc_id, results), figures.error_figure(sc_id, results),
             figures.torque_figure(sc_id, results)]
    specs += [figures.network_figure(sc_id, n, r) for n, r in results.items()
              if figures.has_network(r) and r.t.shape[0] >= 2]
    return specs


#: the audit watches the printed laws run away for AUDIT_DURATION: bounds far beyond the ones
#: derived from the arm's limits (which stop them at 1.4 s), so the error at 5 s is measured
AUDIT_BOUNDS = {"q": 1.0e3, "qd": 1.0e4, "tau": 1.0e9}


def write_audit(out: Path) -> tuple[pd.DataFrame, list[FigureSpec]]:
    """The printed model's defects and the printed laws' divergence: ``audit.csv``,
    ``audit.md`` and two figures in ``out``."""
    import pandas as pd

    from cyltrack import scenarios
    from cyltrack.report import figures
    out.mkdir(parents=True, exist_ok=True)
    pa = PaperArm()
    rep = pa.audit()
    rows = [{"defect": d, "measured": m} for d, m in rep.table()]
    sc = scenarios.get("paper/constant@1")
    laws: dict[str, Result] = {}
    for name in AUDIT_LAWS:
        res = simulate(sc.plant, control.make(name), sc.reference, AUDIT_DURATION, q0=sc.q0,
                       bounds=AUDIT_BOUNDS)
        laws[name] = res
        e = np.abs(res.e[-1])
        rows.append({"defect": f"{name} on the literal set-point, |e| at t = {res.t[-1]:.2f} s",
                     "measured": f"{np.round(e, 4).tolist()}"
                                 + (" (diverged)" if res.diverged else "")})
    df = pd.DataFrame(rows, columns=["defect", "measured"])
    df.to_csv(out / "audit.csv", index=False)
    md = ["| defect | measured |", "|---|---|"] + [f"| {r.defect} | {r.measured} |"
                                                  for r in df.itertuples()]
    (out / "audit.md").write_text("\n".join(md) + "\n")
    ts = np.linspace(0.0, 1.0, 2001)
    det = np.array([pa.det_A(paper_sinusoid(t)) for t in ts])
    specs = [figures.audit_model_figure(ts, det, rep.det_zero_times, rep.grid_q3,
                                        rep.grid_theta, rep.grid_min_eig),
             figures.audit_laws_figure(laws)]
    for spec in specs:
        figures.save_spec(spec, out)
    return df, specs


DEMO_GCODE = Path(str(files("cyltrack") / "data" / "gcode" / "demo_part.gcode"))


def demo_print(gcode: Path, controllers: list[str], out: Path) -> tuple[html.PrintSection, bool]:
    """Track ``gcode`` with ``controllers`` (cyltrack print's pipeline) into ``out``; returns the
    report's printing section and whether a run diverged."""
    import pandas as pd

    from cyltrack.cli.printing import metric_rows, track, write_csv, write_figures
    from cyltrack.printing import prepare_job
    from cyltrack.report import html

    job = prepare_job(gcode)
    tracked = track(job, controllers)
    rows = metric_rows(tracked)
    write_csv(rows, out / "contour_metrics.csv")
    images = write_figures(job, tracked, out)
    table = pd.DataFrame([r for r in rows if r["layer"] == "all"])
    keep = ["controller"] + [c for c in table.columns if c.startswith(("rmse", "max", "p95"))]
    um = table[keep].copy()
    for c in keep[1:]:
        um[c] = um[c] * 1e6
    um.columns = ["controller"] + [f"{c} [µm]" for c in keep[1:]]
    desc = (f"{gcode.name}: {job.selection.describe()}, {job.path.n_segments} segments, "
            f"{job.duration:.1f} s of motion; contour error = distance from the tool tip to the "
            f"commanded path (not the time-indexed error), also in print/contour_metrics.csv")
    return (html.PrintSection(gcode.name, desc, um, tuple(images)),
            any(tr.result.diverged for tr in tracked.values()))


def write_outputs(runs: Runs, out: Path, *, controllers: list[str], command: str,
                  audit: bool = True, printing: html.PrintSection | None = None,
                  samples: int = 0, seed: int = 0, pngs: bool = True,
                  ) -> tuple[pd.DataFrame, list[tables.Claim]]:
    """metrics.csv/.md, metrics_whole.csv, margins.csv, claims.md/.csv, figures/ (the PNGs,
    with ``pngs``), audit/ and report.html for ``runs``; the claims from ``samples`` paired
    samples per scenario (0: no claims are judged)."""
    import pandas as pd

    from cyltrack import margins
    from cyltrack.report import figures, html, tables
    out.mkdir(parents=True, exist_ok=True)
    all_rows: list[dict[str, Any]] = []
    whole_rows: list[dict[str, Any]] = []
    sections = []
    margin_frames = []
    for sc_id, (sc, results) in runs.items():
        sc_rows: list[dict[str, Any]] = []
        sc_margins = []
        for name, res in results.items():
            if res.t.shape[0] >= 2:
                m = sc.metrics(res)
                mw = res.metrics(band=sc.metrics_band, atol=sc.metrics_atol)
                sc_margins.append(margins.frame(margins.margins(res, _window(sc, res)),
                                                scenario=sc_id))
            else:  # diverged at once: nothing to measure
                m = mw = {k: np.full(3, np.nan) for k in tables.METRIC_NAMES}
            sc_rows += tables.rows(sc_id, name, m, res.diverged)
            whole_rows += tables.rows(sc_id, name, mw, res.diverged)
        all_rows += sc_rows
        specs = scenario_figures(sc_id, results)
        for spec in specs if pngs else ():
            figures.save_spec(spec, out / "figures")
        sc_mf = (pd.concat(sc_margins, ignore_index=True) if sc_margins
                 else margins.frame([], scenario=sc_id))
        margin_frames.append(sc_mf)
        sections.append(html.Section(sc_id, sc.description, specs, tables.frame(sc_rows),
                                     sc_mf))
    df = tables.frame(all_rows)
    df.to_csv(out / "metrics.csv", index=False)
    (out / "metrics.md").write_text(tables.markdown(df))
    tables.frame(whole_rows).to_csv(out / "metrics_whole.csv", index=False)
    mdf = pd.concat(margin_frames, ignore_index=True)
    mdf.to_csv(out / "margins.csv", index=False)
    paired = simulate_paired(runs, samples, seed) if samples else {}
    tuned = tuned_sets(runs) if samples else {}
    paired_t = simulate_paired(runs, samples, seed, tuned) if tuned else {}
    claims = (tables.claims(paired, seed=seed)
              + tables.claims(paired_t, seed=seed, gains=tables.TUNED))
    tables.claims_frame(claims).to_csv(out / "claims.csv", index=False)
    divs = (pd.concat([tables.divergence_frame(paired),
                       tables.divergence_frame(paired_t, tables.TUNED)], ignore_index=True)
            if paired else None)
    (out / "claims.md").write_text(tables.claims_markdown(claims, mdf, divs))
    audit_df, audit_specs = write_audit(out / "audit") if audit else (None, [])
    html.write(out / "report.html", title="cyltrack: the ASMC-NN paper reproduced",
               version=cyltrack.__version__, command=command, controllers=controllers,
               claims=claims, sections=sections, metrics=df, audit_table=audit_df,
               audit_figures=audit_specs, printing=printing, tuned=tuned_sections(runs))
    return df, claims


def _window(sc: Scenario, res: Result) -> tuple[float, float] | None:
    """The window ``Scenario.metrics`` scores ``res`` over (:meth:`Scenario.score_window`)."""
    return sc.score_window(res)


def _diverged(runs: Runs) -> list[str]:
    return [f"{sid} · {n}: {r.divergence.message}" for sid, (_, rs) in runs.items()
            for n, r in rs.items() if r.divergence is not None]


#: what write_outputs writes every time (audit/ and print/ where asked)
OUTPUTS = ("metrics.csv", "metrics.md", "metrics_whole.csv", "margins.csv", "claims.md",
           "claims.csv", "figures/", "report.html")


def _finish(runs: Runs, out: Path, *, audit: bool, demo: bool = False, pngs: bool = True,
            extra_divergence: bool = False) -> None:
    wrote = [*(o for o in OUTPUTS if pngs or o != "figures/"), *(["audit/"] if audit else []),
             *(["print/"] if demo else [])]
    console.print(f"wrote {out}/: {', '.join(wrote)}", highlight=False, markup=False)
    div = _diverged(runs)
    if div or extra_divergence:
        for line in div:
            console.print(f"[yellow]diverged:[/yellow] {escape(line)}", highlight=False)
        raise typer.Exit(1)


DurationOpt = Annotated[float | None, typer.Option(
    min=1e-9, help="override every scenario's duration (s), e.g. for a quick look; a metrics "
                   "window that no longer fits is dropped")]
AuditOpt = Annotated[bool, typer.Option(help="also write audit/ (the printed model and laws)")]
PrintOpt = Annotated[bool, typer.Option(
    "--print/--no-print", help="also track a G-code part with the controllers (print/)")]
FiguresOpt = Annotated[bool, typer.Option(
    "--figures/--no-figures",
    help="also write the figures as PNGs in figures/ (report.html always has them, "
         "interactive); matplotlib's drawing is most of a run's time")]
SamplesOpt = Annotated[int, typer.Option(
    min=0, help="paired samples of each scenario's uncertainty (its [vary] table) on which the "
                "claims are judged, every controller on the same draws (0: judge none)")]
SeedOpt = Annotated[int, typer.Option(min=0, help="root seed of the paired samples' draws and "
                                                  "of the bootstrap")]
GcodeOpt = Annotated[Path | None, typer.Option(
    help="G-code file for the demo print (default: the part shipped with cyltrack)")]


def warmup_items(ctrls: list[str], *, audit: bool, samples: int) -> list[str]:
    """What reproduce's warm-up process compiles (:mod:`cyltrack.sim.warmup`), in its order,
    while this process compiles the single-rollout engine and runs from the first law on: the
    batch engine of the paired samples, then the laws from the last (cyltrack's own only)."""
    laws = [c for c in ctrls if control.is_builtin(control.resolve(c))]
    items = ["batch"] if samples else []
    items += [warmup.law_item(c) for c in reversed(laws)]
    items += [warmup.law_item(c) for c in AUDIT_LAWS if audit and c not in laws]
    return items


@app.command()
def reproduce(
    out: Annotated[Path, typer.Option(help="output directory")] = Path(OUT),
    scenario: Annotated[list[str] | None, typer.Option(
        "--scenarios", help="scenario ids or TOML paths (repeat the option); default: the "
                            "paper's four")] = None,
    controller: Annotated[list[str] | None, controllers_option(
        ", ".join(DEFAULT_CONTROLLERS))] = None,
    duration: DurationOpt = None,
    audit: AuditOpt = True,
    demo: PrintOpt = True,
    pngs: FiguresOpt = True,
    gcode: GcodeOpt = None,
    samples: SamplesOpt = 30,
    seed: SeedOpt = 0,
) -> None:
    """Run every paper scenario with every controller; write metrics.csv/.md, claims.md,
    figures/, audit/, print/ (a G-code part tracked by each controller) and report.html
    into OUT.

    Exit codes: 0 ok, 1 a run diverged (outputs still written), 2 bad input, 3 failed while
    running, 130 interrupted.
    """
    from cyltrack import scenarios
    ids = list(scenario) if scenario else list(scenarios.PAPER)
    ctrls = controller_names(controller) or list(DEFAULT_CONTROLLERS)
    try:
        _check_controllers(ctrls)
        # the runs the check prepares are the ones simulate_all runs: prepared once
        prepared: dict[str, dict[str, Prepared]] = {}
        scs = _resolve(ids, duration, ctrls, prepared)
    except ValueError as exc:
        raise _bad(str(exc)) from None
    if gcode is not None and not gcode.is_file():
        raise _bad(f"gcode: no such file {str(gcode)!r}")
    writable("out", out)
    warmup.start(warmup_items(ctrls, audit=audit, samples=samples))
    try:
        runs = simulate_all(scs, ctrls, prepared)
        printing, print_diverged = None, False
        if demo:
            try:
                printing, print_diverged = demo_print(gcode or DEMO_GCODE, ctrls, out / "print")
            except ValueError as exc:  # a malformed or unreachable G-code file
                raise _bad(str(exc)) from None
        _, claims = write_outputs(runs, out, controllers=ctrls, command=_command(),
                                  audit=audit, pngs=pngs, printing=printing, samples=samples,
                                  seed=seed)
    finally:
        warmup.stop()
    console.print(cli_tables.claims_table(claims))
    if print_diverged:
        console.print("[yellow]diverged:[/yellow] a run of the demo print (see print/)")
    _finish(runs, out, audit=audit, demo=demo, pngs=pngs, extra_divergence=print_diverged)


@app.command()
def run(
    scenario: Annotated[str, typer.Argument(help="scenario id (e.g. paper/constant) or a path "
                                                 "to a scenario TOML file")],
    controller: Annotated[list[str] | None, controllers_option(
        "the scenario's list, else " + ", ".join(DEFAULT_CONTROLLERS))] = None,
    out: Annotated[Path, typer.Option(help="output directory")] = Path(OUT),
    duration: DurationOpt = None,
    audit: Annotated[bool, typer.Option(
        help="also write audit/ (the printed model and laws; reproduce writes it by default)")
    ] = False,
    samples: Annotated[int, typer.Option(
        min=0, help="paired samples of the scenario's uncertainty for claims.md/.csv (0: judge "
                    "no claim, the quick look)")] = 0,
    seed: SeedOpt = 0,
    pngs: FiguresOpt = False,
) -> None:
    """Run one scenario with the given controllers; write the same files as reproduce (the
    PNG figures only with --figures: report.html has them, interactive).

    Exit codes: 0 ok, 1 a run diverged (outputs still written), 2 bad input, 3 failed while
    running, 130 interrupted.
    """
    try:
        named = controller_names(controller)
        if named:
            _check_controllers(named)
        prepared: dict[str, dict[str, Prepared]] = {}
        (sc,) = _resolve([scenario], duration, named, prepared)
    except ValueError as exc:
        raise _bad(str(exc)) from None
    ctrls = named or list(sc.controllers or DEFAULT_CONTROLLERS)
    writable("out", out)
    runs = simulate_all([sc], ctrls, prepared)
    df, _ = write_outputs(runs, out, controllers=ctrls, command=_command(), audit=audit,
                          pngs=pngs,
                          samples=samples, seed=seed)
    for table in cli_tables.metrics_tables(df):
        console.print(table)
    for line in network_lines(runs):
        console.print(line, highlight=False, soft_wrap=True, markup=False)
    _finish(runs, out, audit=audit, pngs=pngs)


def network_lines(runs: Runs) -> list[str]:
    """One line per neural law's run: its regressor's rank and condition
    (:func:`cyltrack.control.regressor.regressor_stats`, over the whole run)."""
    from threadpoolctl import threadpool_limits

    from cyltrack.control.regressor import has_network, regressor_stats
    out = []
    for sid, (sc, results) in runs.items():
        for name, res in results.items():
            ctrl = sc.controller(name)
            if not has_network(ctrl) or res.divergence is not None or res.t.shape[0] < 2:
                continue
            # a tall, skinny SVD: one BLAS thread is as fast, and on a shared 2-vCPU machine a
            # second one made each SVD take 0.4-0.9 s instead of 0.02-0.07 s, waiting for it
            with threadpool_limits(limits=1, user_api="blas"):
                stats = regressor_stats(res, ctrl)
            out.append(f"{sid} · {name}: regressor Φ {stats.summary()}")
    return out


@app.command("scenarios")
def list_scenarios(
    schema: Annotated[bool, typer.Option("--schema", help="print the scenario files' JSON "
                                                          "schema instead")] = False,
    check: Annotated[list[Path] | None, typer.Option(
        help="validate these scenario files (repeat the option) and exit")] = None,
) -> None:
    """List the shipped scenario ids, one per line.

    Exit codes: 0 ok, 2 a file given to --check is invalid (the message names file, key and
    constraint; --check makes every check `run` makes, the resource limits included).
    """
    from cyltrack import scenarios
    from cyltrack.scenarios import ScenarioError
    if schema:
        typer.echo(json.dumps(scenarios.json_schema(), indent=2, ensure_ascii=False))
        return
    if check:
        for p in check:
            try:
                sc = scenarios.load(p)
                sc.check(list(sc.controllers or DEFAULT_CONTROLLERS))
            except ScenarioError as exc:
                raise _bad(str(exc)) from None
            typer.echo(f"{p}: ok")
        return
    for k in scenarios.SCENARIOS:
        typer.echo(k)


@app.command()
def audit(out: Annotated[Path, typer.Option(help="output directory")] = Path(OUT) / "audit",
          ) -> None:
    """Check the printed model and laws; write audit.csv, audit.md and figures into OUT."""
    df, _ = write_audit(writable("out", out))
    for r in df.itertuples():
        console.print(f"- {r.defect}: {r.measured}", highlight=False, markup=False)
    console.print(f"wrote {out}/audit.csv, audit.md, audit_printed_model.png, "
                  f"audit_printed_laws.png", highlight=False, markup=False)


def _command() -> str:
    args = sys.argv[1:]
    return "cyltrack " + " ".join(args) if args else "cyltrack"
