"""``cyltrack print FILE.gcode``: track a real G-code toolpath with every controller (issue 7).

The orchestration lives here (the printing layer knows nothing of controllers):
:func:`~cyltrack.printing.job.prepare_job` makes the placed, timed joint reference of the
selection; :func:`track` simulates it with each controller (plant: the nominal
:class:`~cyltrack.CylindricalArm`, or one carrying ``payload`` kg at the tip; the controllers'
model is always the nominal arm) starting on the reference; the tip FK(q) gives the contour
error per sample; :func:`metric_rows` tabulates it per layer, over all samples and while
extruding, beside the time-indexed joint and tip errors.

Options beyond the selection: the placement (``--radius``, ``--azimuth`` in degrees,
``--base-height``, ``--rotation`` in degrees, or ``--offset x,y,z`` in m instead of the first
three), the planner (``--a-max``, ``--v-max``, ``--junction-deviation``; left out, the file's
M201–M205 where it states them, ``--no-file-limits`` to ignore those) and the reader
(``--rapid`` mm/min for G0, ``--initial-z`` mm for a 2-D program, ``--home x,y,z`` mm for G28,
``--lenient``); :mod:`cyltrack.printing.gcode` and :mod:`cyltrack.printing.timing` say what each
means. Messages are printed verbatim (rich markup escaped).

Outputs in ``--out``: ``contour_metrics.csv`` (one row per controller and layer, plus a row
``layer=all``), ``joint_metrics.csv`` (:func:`cyltrack.metrics.summary` per controller and
joint over the whole run), ``job.json`` (selection, placement, G-code report, timings),
``figures/print_xy_contour.png``, ``figures/print_path_3d.png``,
``figures/print_contour_time.png`` and ``figures/print_layer<L>.gif`` (the first controller,
the first printed layer of the selection).
"""

from __future__ import annotations

import csv
import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.markup import escape

from cyltrack import control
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
from cyltrack.metrics import METRIC_NAMES
from cyltrack.model.arm import CylindricalArm
from cyltrack.printing.contour import ContourError
from cyltrack.printing.job import (
    PrintJob,
    contour_rows,
    parse_layers,
    parse_window,
    prepare_job,
)
from cyltrack.printing.placement import Placement
from cyltrack.sim.result import Result
from cyltrack.sim.simulate import simulate
from cyltrack.validation import FloatArray

CONTOUR_KEYS = ("rmse", "max", "p95", "n")


@dataclass(frozen=True)
class Tracked:
    """One controller's run on a job: the rollout, the tip FK(q) (M, 3) m, the contour error
    per sample, and the time-indexed tip error ‖p_d(t) − p(t)‖ (M,) m."""

    name: str
    result: Result
    tip: FloatArray
    contour: ContourError
    tip_error: FloatArray
    seconds: float


def track(job: PrintJob, controllers: Sequence[str], *, plant: CylindricalArm | None = None,
          model: CylindricalArm | None = None) -> dict[str, Tracked]:
    """Simulate ``job`` with each named controller (``simulate`` on the job's grid, from the
    job's start state) and measure its contour error. ``plant`` and ``model`` default to the
    nominal arm of the job's parameters."""
    nominal = model if model is not None else CylindricalArm(job.params)
    true = plant if plant is not None else nominal
    p_d = job.timed.p
    out: dict[str, Tracked] = {}
    for name in controllers:
        t0 = time.perf_counter()
        res = simulate(true, control.make(name), job.reference, job.duration, q0=job.q0,
                       qd0=job.qd0, dt_control=job.dt, nominal=nominal)
        tip = job.tip(res.q)
        ce = job.contour(res.q)
        err = np.linalg.norm(p_d[: tip.shape[0]] - tip, axis=1)
        out[name] = Tracked(name, res, tip, ce, err, time.perf_counter() - t0)
    return out


def metric_rows(tracked: dict[str, Tracked]) -> list[dict[str, Any]]:
    """contour_metrics.csv rows: controller, layer, contour rmse/max/p95/n over all samples and
    while extruding (m), then over the same samples the time-indexed errors: joint RMS and max
    |e_j| (rad, m, m) and tip ‖p_d − p‖ RMS and max (m); diverged."""
    rows: list[dict[str, Any]] = []
    for name, tr in tracked.items():
        e = tr.result.e
        for crow in contour_rows(tr.contour):
            lay = crow["layer"]
            sel = (np.ones(e.shape[0], dtype=bool) if lay == "all"
                   else tr.contour.layer == lay)
            row: dict[str, Any] = {"controller": name, **crow}
            for j in range(3):
                ej = e[sel, j]
                row[f"joint_rmse_{j + 1}"] = float(np.sqrt(np.mean(ej**2)))
                row[f"joint_max_{j + 1}"] = float(np.abs(ej).max())
            te = tr.tip_error[sel]
            row["tip_rmse"] = float(np.sqrt(np.mean(te**2)))
            row["tip_max"] = float(te.max())
            row["diverged"] = tr.result.diverged
            rows.append(row)
    return rows


def joint_rows(tracked: dict[str, Tracked]) -> list[dict[str, Any]]:
    """joint_metrics.csv rows: :func:`cyltrack.metrics.summary` per controller and joint."""
    rows = []
    for name, tr in tracked.items():
        res = tr.result
        m = res.metrics() if res.t.size >= 2 else {k: np.full(3, math.nan) for k in METRIC_NAMES}
        for j in range(3):
            rows.append({"controller": name, "joint": j + 1,
                         **{k: float(m[k][j]) for k in METRIC_NAMES},
                         "diverged": res.diverged})
    return rows


def write_csv(rows: list[dict[str, Any]], path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return path


def write_figures(job: PrintJob, tracked: dict[str, Tracked], out: Path, *, frames: int = 40,
                  animation: bool = True) -> list[Path]:
    """The three figures and (with ``animation``) the GIF; returns the files written."""
    from cyltrack.report import printing as rp

    pts, ext, _ = job.commanded
    traces = {n: rp.Trace(tr.result.t, tr.tip, tr.contour.distance, tr.contour.extruding,
                          tr.result.diverged) for n, tr in tracked.items()}
    title = f"{job.source}: {job.selection.describe()}"
    fig_dir = out / "figures"
    files = [
        rp.save(rp.plot_contour_xy(pts, ext, traces, title=title),
                fig_dir / "print_xy_contour.png"),
        rp.save(rp.plot_path_3d(pts, ext, traces, title=title), fig_dir / "print_path_3d.png"),
        rp.save(rp.plot_contour_time(traces, {n: tr.tip_error for n, tr in tracked.items()},
                                     title=title), fig_dir / "print_contour_time.png"),
    ]
    if animation:
        first = next(iter(tracked.values()))
        m = first.tip.shape[0]
        lay = job.layer[:m]
        printed = [int(x) for x in np.unique(lay[job.extruding[:m] & (lay >= 0)])]
        layer = printed[0] if printed else int(lay[0])
        sel = np.flatnonzero(lay == layer)
        k0, k1 = int(sel[0]), int(sel[-1]) + 1
        files.append(rp.animate_print(
            fig_dir / f"print_layer{layer}.gif", first.result.q[k0:k1], first.tip[k0:k1],
            first.result.t[k0:k1], pts, ext, job.extruding[k0:k1], job.params, frames=frames,
            title=f"{first.name}, {job.source} layer {layer}"))
    return files


def _bad(msg: str) -> typer.Exit:
    return error(msg)


def _numbers(name: str, spec: str | None, unit: str) -> tuple[float, float, float] | None:
    """An 'x,y,z' option as three finite numbers."""
    if spec is None:
        return None
    parts = spec.split(",")
    try:
        vals = [float(x) for x in parts]
    except ValueError:
        vals = []
    if len(vals) != 3 or not all(math.isfinite(x) for x in vals):
        raise ValueError(f"{name}: expected three finite numbers 'x,y,z' in {unit}, got {spec!r}")
    return vals[0], vals[1], vals[2]


def _positive(name: str, value: float | None) -> None:
    if value is not None and not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name}: must be a finite number > 0, got {value}")


@app.command("print")
def print_gcode(
    file: Annotated[Path, typer.Argument(help="G-code file (slicer, CNC, plasma or laser)")],
    controller: Annotated[list[str] | None, controllers_option(
        "the six reproduce uses")] = None,
    layers: Annotated[str | None, typer.Option(
        help="layers to print: '3', '3-5' or '0,2,5-7' (default: all)")] = None,
    moves: Annotated[int | None, typer.Option(
        help="only the first N segments (of the selected layers)")] = None,
    window: Annotated[str | None, typer.Option(
        help="time window 't0:t1' (s) of the selection's plan")] = None,
    out: Annotated[Path, typer.Option(help="output directory")] = Path(OUT) / "print",
    lenient: Annotated[bool, typer.Option(
        help="skip malformed G-code lines with a warning instead of failing")] = False,
    payload: Annotated[float, typer.Option(
        help="point mass (kg) at the tip of the simulated arm; controllers keep the nominal "
        "model")] = 0.0,
    radius: Annotated[float | None, typer.Option(
        help="placement: radius (m) of the part's centroid from the arm's axis [default: "
        "0.6]")] = None,
    azimuth: Annotated[float | None, typer.Option(
        help="placement: azimuth (deg) of the part's centroid [default: 0]")] = None,
    base_height: Annotated[float | None, typer.Option(
        help="placement: height (m) of the part's lowest working point [default: 0.1]")] = None,
    rotation: Annotated[float, typer.Option(
        help="placement: rotation (deg) of the part about the vertical axis")] = 0.0,
    offset: Annotated[str | None, typer.Option(
        help="placement 'x,y,z' (m): p_robot = R_z(rotation) p_bed + offset, instead of "
        "--radius/--azimuth/--base-height")] = None,
    a_max: Annotated[float | None, typer.Option(
        help="tip acceleration limit (m/s²) [default: the file's M204/M201, else 1]")] = None,
    v_max: Annotated[float | None, typer.Option(
        help="tip speed limit (m/s) [default: the feedrates and the file's M203]")] = None,
    junction_deviation: Annotated[float | None, typer.Option(
        help="junction deviation (m) at corners [default: the file's M205 J, else its M205 "
        "X/Y jerk, else 1e-5]")] = None,
    file_limits: Annotated[bool, typer.Option(
        help="use the file's M201-M205 machine limits where it states them")] = True,
    rapid: Annotated[float | None, typer.Option(
        help="rapid rate (mm/min) of G0 moves, as CNC controllers do [default: G0 moves at "
        "the modal F, as printer firmware does]")] = None,
    initial_z: Annotated[float | None, typer.Option(
        help="Z (mm) of a 2-D program while it has not set Z")] = None,
    home: Annotated[str | None, typer.Option(
        help="home position 'x,y,z' (mm, the file's frame) that G28 moves to [default: G28 "
        "leaves the homed axes unknown]")] = None,
    frames: Annotated[int, typer.Option(help="GIF frame count")] = 40,
    animation: Annotated[bool, typer.Option(help="write the GIF")] = True,
    figures: Annotated[bool, typer.Option(help="write figures (and the GIF)")] = True,
) -> None:
    """Track a G-code toolpath with each controller; write contour-error metrics, figures and a
    GIF of the arm printing a layer. Exit 0 ok, 1 a run diverged, 2 bad input."""
    names = controller_names(controller) or list(DEFAULT_CONTROLLERS)
    try:
        for n in names:
            control.resolve(n)  # cyltrack's, registered, an entry point or module:Class
        if frames < 1:
            raise ValueError(f"frames: must be >= 1, got {frames}")
        if payload < 0.0 or not math.isfinite(payload):
            raise ValueError(f"payload: must be a finite mass >= 0 kg, got {payload}")
        for name, val in (("a-max", a_max), ("v-max", v_max), ("rapid", rapid)):
            _positive(name, val)
        if junction_deviation is not None and not (math.isfinite(junction_deviation)
                                                   and junction_deviation >= 0.0):
            raise ValueError(f"junction-deviation: must be a finite number >= 0 m, got "
                             f"{junction_deviation}")
        off = _numbers("offset", offset, "m")
        home_mm = _numbers("home", home, "mm")
        if off is not None and (radius, azimuth, base_height) != (None, None, None):
            raise ValueError("offset: give either --offset or --radius/--azimuth/--base-height, "
                             "not both")
        if not math.isfinite(rotation):
            raise ValueError(f"rotation: must be finite, got {rotation}")
        rot = math.radians(rotation)
        placement = None if off is None else Placement(off, rot)
        writable("out", out)
        t0 = time.perf_counter()
        job = prepare_job(file, layers=None if layers is None else parse_layers(layers),
                          moves=moves, window=None if window is None else parse_window(window),
                          placement=placement,
                          radius=0.6 if radius is None else radius,
                          azimuth=math.radians(0.0 if azimuth is None else azimuth),
                          base_height=0.1 if base_height is None else base_height,
                          rotation=rot, a_max=a_max, v_max=v_max,
                          junction_deviation=junction_deviation, file_limits=file_limits,
                          lenient=lenient, home=home_mm, rapid_feedrate=rapid,
                          initial_z=initial_z)
        t_prep = time.perf_counter() - t0
    except ValueError as exc:  # GcodeError and UnreachablePathError are ValueErrors
        raise _bad(str(exc)) from None
    for w in job.full.report.warnings:
        console.print(f"[yellow]warning:[/yellow] line {w.line}: {escape(w.message)}: "
                      f"{escape(repr(w.text.strip()))}", highlight=False)
    nominal = CylindricalArm(job.params)
    plant = nominal.with_payload(payload) if payload > 0.0 else nominal
    console.print(f"{job.source}: {job.selection.describe()}, {job.path.n_segments} segments, "
                  f"{job.duration:.3f} s at dt = {job.dt * 1e3:g} ms", highlight=False,
                  markup=False)
    tracked = track(job, names, plant=plant, model=nominal)
    rows = metric_rows(tracked)
    write_csv(rows, out / "contour_metrics.csv")
    write_csv(joint_rows(tracked), out / "joint_metrics.csv")
    written = [out / "contour_metrics.csv", out / "joint_metrics.csv"]
    if figures:
        written += write_figures(job, tracked, out, frames=frames, animation=animation)
    meta = {**job.describe(), "controllers": names, "payload_kg": payload,
            "prepare_seconds": t_prep,
            "simulate_seconds": {n: tr.seconds for n, tr in tracked.items()},
            "diverged": {n: (None if tr.result.divergence is None
                             else tr.result.divergence.message) for n, tr in tracked.items()},
            "gcode_report": job.full.report.summary()}
    (out / "job.json").write_text(json.dumps(meta, indent=2))
    written.append(out / "job.json")
    _table(rows)
    console.print("wrote " + ", ".join(str(p) for p in written), highlight=False, markup=False)
    if any(tr.result.diverged for tr in tracked.values()):
        for tr in tracked.values():
            if tr.result.divergence is not None:
                console.print(f"[red]diverged:[/red] {escape(tr.name)}: "
                              f"{escape(tr.result.divergence.message)}")
        raise typer.Exit(1)


def _table(rows: list[dict[str, Any]]) -> None:
    from rich.table import Table

    tab = Table(title="contour error (µm), layer = all")
    for col in ("controller", "RMS extruding", "max extruding", "p95 extruding", "RMS all",
                "max all", "tip RMS (time-indexed)"):
        tab.add_column(col)
    for r in rows:
        if r["layer"] != "all":
            continue
        tab.add_row(r["controller"] + (" (diverged)" if r["diverged"] else ""),
                    *(f"{r[k] * 1e6:.3g}" for k in ("rmse_extruding", "max_extruding",
                                                    "p95_extruding", "rmse", "max",
                                                    "tip_rmse")))
    console.print(tab)
