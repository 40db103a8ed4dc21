"""Figures from results, described once and drawn twice: as matplotlib PNGs and as interactive
plotly figures (:mod:`cyltrack.report.interactive`).

A :class:`FigureSpec` is a grid of :class:`Panel` s, each a list of :class:`Line` s (or one
:class:`Heatmap`) with its axis labels: the data of a figure without its drawing. The builders
(``response_figure`` … ``audit_laws_figure``) make specs from results; :func:`to_matplotlib` draws
one. Tests check the specs and the drawn axes by structure (panels, lines, labels), not pixels.

The paper's figures per scenario: joint responses (desired vs each controller) and tracking
errors per joint; ours in addition: control torques, τ_NN against the true lumped uncertainty Δ
(where the result carries it) and ‖W‖(t).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cyltrack.sim.result import Result
from cyltrack.validation import FloatArray

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def _pyplot() -> Any:
    """matplotlib's pyplot on the Agg backend, imported when a PNG is drawn: the specs and the
    interactive report need none of it, and importing it took ~0.7 s of every ``cyltrack run``
    (AMD EPYC, cProfile)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt

JOINTS = ("θ1 [rad]", "q2 [m]", "q3 [m]")
ERRORS = ("e1 [rad]", "e2 [m]", "e3 [m]")
TORQUES = ("τ1 [N·m]", "τ2 [N]", "τ3 [N]")
NN_DIAG = ("tau_nn1", "tau_nn2", "tau_nn3", "W_norm")


@dataclass(frozen=True)
class Line:
    x: FloatArray
    y: FloatArray
    label: str
    dashed: bool = False
    color: str | None = None


@dataclass(frozen=True)
class Heatmap:
    x: FloatArray
    y: FloatArray
    z: FloatArray  # shape (len(y), len(x))
    label: str
    zero_contour: bool = True


@dataclass(frozen=True)
class Panel:
    title: str
    xlabel: str
    ylabel: str
    lines: tuple[Line, ...] = ()
    heatmap: Heatmap | None = None
    vlines: tuple[float, ...] = ()
    logy: bool = False
    logx: bool = False


@dataclass(frozen=True)
class FigureSpec:
    name: str   # file stem and HTML anchor
    title: str
    panels: tuple[Panel, ...]
    ncols: int = 3
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def nrows(self) -> int:
        return -(-len(self.panels) // self.ncols)


def slug(scenario_id: str) -> str:
    """A file-name form of an id: ``paper/constant@1`` → ``paper_constant-v1``."""
    return scenario_id.replace("/", "_").replace("@", "-v")


def _label(name: str, res: Result) -> str:
    return name + (" (diverged)" if res.diverged else "")


def _first(results: Mapping[str, Result]) -> Result:
    if not results:
        raise ValueError("results: expected at least one result, got none")
    return next(iter(results.values()))


def response_figure(scenario_id: str, results: Mapping[str, Result]) -> FigureSpec:
    """The paper's response figure: per joint, q_d (dashed) and q of each controller."""
    ref = _first(results)
    panels = []
    for j in range(3):
        lines = [Line(ref.t, ref.q_d[:, j], "desired", dashed=True, color="black")]
        lines += [Line(r.t, r.q[:, j], _label(n, r)) for n, r in results.items()]
        panels.append(Panel(f"joint {j + 1}", "t [s]", JOINTS[j], tuple(lines)))
    return FigureSpec(f"{slug(scenario_id)}_response", f"{scenario_id}: joint responses",
                      tuple(panels))


def _per_joint(scenario_id: str, results: Mapping[str, Result], what: str, attr: str,
               labels: Sequence[str], title: str) -> FigureSpec:
    _first(results)
    panels = [Panel(f"joint {j + 1}", "t [s]", labels[j],
                    tuple(Line(r.t, getattr(r, attr)[:, j], _label(n, r))
                          for n, r in results.items())) for j in range(3)]
    return FigureSpec(f"{slug(scenario_id)}_{what}", f"{scenario_id}: {title}", tuple(panels))


def error_figure(scenario_id: str, results: Mapping[str, Result]) -> FigureSpec:
    """The paper's tracking-error figure: e = q_d − q per joint, one line per controller."""
    return _per_joint(scenario_id, results, "error", "e", ERRORS, "tracking errors e = q_d − q")


def torque_figure(scenario_id: str, results: Mapping[str, Result]) -> FigureSpec:
    """Applied control torques per joint, one line per controller."""
    return _per_joint(scenario_id, results, "torque", "tau", TORQUES, "control torques")


def has_network(res: Result) -> bool:
    return all(k in res.diag for k in NN_DIAG)


def network_figure(scenario_id: str, name: str, res: Result) -> FigureSpec:
    """τ_NN per joint against the true lumped uncertainty Δ (when ``res.delta`` is set), and the
    weights' Frobenius norm ‖W‖_F(t)."""
    if not has_network(res):
        raise ValueError(f"res: controller {name!r} reports no network ({', '.join(NN_DIAG)})")
    delta = getattr(res, "delta", None)
    panels = []
    for j in range(3):
        lines = [Line(res.t, res.diag[f"tau_nn{j + 1}"], "τ_NN")]
        if delta is not None:
            lines.append(Line(res.t, np.asarray(delta)[:, j], "Δ (true)", dashed=True,
                              color="black"))
        panels.append(Panel(f"joint {j + 1}", "t [s]", f"τ_NN{j + 1} {TORQUES[j][3:]}",
                            tuple(lines)))
    panels.append(Panel("network weights", "t [s]", "‖W‖_F",
                        (Line(res.t, res.diag["W_norm"], "‖W‖_F"),)))
    return FigureSpec(f"{slug(scenario_id)}_network_{name}",
                      f"{scenario_id}: {name} network output and weights", tuple(panels),
                      ncols=4, meta={"delta": delta is not None})


def audit_model_figure(t: FloatArray, det: FloatArray, zeros: Sequence[float],
                       grid_q3: FloatArray, grid_theta: FloatArray,
                       min_eig: FloatArray) -> FigureSpec:
    """The printed model: det A along the paper's sinusoid (its zeros marked), and the smallest
    eigenvalue of sym(A) over (q3, θ1) with its zero contour (A indefinite where negative)."""
    return FigureSpec("audit_printed_model", "the printed model A(q)", (
        Panel("det A(q(t)) on the paper's sinusoid", "t [s]", "det A", (Line(t, det, "det A"),),
              vlines=tuple(float(z) for z in zeros)),
        Panel("smallest eigenvalue of sym(A)", "q3 [m]", "θ1 [rad]",
              heatmap=Heatmap(grid_q3, grid_theta, min_eig, "λ_min [kg]")),
    ), ncols=2)


def audit_laws_figure(results: Mapping[str, Result]) -> FigureSpec:
    """‖e(t)‖ of the printed laws and the corrected ones on the literal set-point (log scale)."""
    lines = tuple(Line(r.t, np.maximum(np.linalg.norm(r.e, axis=1), 1e-12), _label(n, r),
                       dashed=n.endswith("-paper")) for n, r in results.items())
    return FigureSpec("audit_printed_laws", "printed vs corrected laws on paper/constant",
                      (Panel("tracking error norm", "t [s]", "‖e‖", lines, logy=True),), ncols=1)


# -- matplotlib ----------------------------------------------------------------------------------

#: a PNG line keeps at most this many samples (:func:`envelope`): four per bin of a panel's
#: ~500 pixel columns, so the drawing is the same and savefig does not draw 20,000 segments
PNG_POINTS = 2400


def pareto_figure(scenario_id: str, fronts: Any) -> FigureSpec:
    """The Pareto fronts of a benchmark (:func:`cyltrack.sweep.benchmark.fronts`: each law's
    non-dominated trials, objective against chattering and against energy, as fractions of the
    bounds) as a step line per law; both axes logarithmic."""
    panels = []
    for axis, xlabel in (("chattering", "chattering / bound (max over joints and plants)"),
                         ("energy", "energy / full-scale energy")):
        g = fronts[fronts.axis == axis]
        lines = []
        for name, h in g.groupby("controller", sort=False):
            x, y = h.x.to_numpy(dtype=float), h.y.to_numpy(dtype=float)
            # a step line through the front (post: each point holds until the next)
            xs = np.repeat(x, 2)[1:]
            ys = np.repeat(y, 2)[:-1]
            lines.append(Line(xs, ys, str(name)))
        panels.append(Panel(f"objective against {axis}", xlabel, "tip RMSE on the tuning "
                            "plants [m]", tuple(lines), logy=True, logx=True))
    return FigureSpec(f"{slug(scenario_id)}_pareto", f"{scenario_id}: non-dominated trials per "
                      "law (cyltrack benchmark)", tuple(panels), ncols=2)


def envelope(x: FloatArray, y: FloatArray, max_points: int) -> tuple[FloatArray, FloatArray]:
    """At most ``max_points`` samples of the line (x, y) that draw as it does: the samples are
    cut into ``max_points // 4`` runs of equal length and each keeps its first, last, smallest
    and largest, in order, so peaks and a chattering band survive (every-k-th-sample thinning
    would alias them away). Lines that are short enough are returned as they are."""
    x, y = np.asarray(x), np.asarray(y)
    n = y.shape[0]
    if n <= max_points or max_points < 4:
        return x, y
    bins = max_points // 4
    w = -(-n // bins)
    pad = np.concatenate([y, np.full(bins * w - n, y[-1])]).reshape(bins, w)
    start = np.arange(bins) * w
    with np.errstate(invalid="ignore"):
        lo = start + np.argmin(pad, axis=1)
        hi = start + np.argmax(pad, axis=1)
    idx = np.unique(np.minimum(np.concatenate([start, lo, hi, start + w - 1, [n - 1]]), n - 1))
    return x[idx], y[idx]


def to_matplotlib(spec: FigureSpec) -> Figure:
    """Draw a spec: one axes per panel, one matplotlib line per :class:`Line` (vertical markers
    and contours are not lines)."""
    fig, axes = _pyplot().subplots(spec.nrows, spec.ncols, squeeze=False,
                                   constrained_layout=True,
                                   figsize=(4.4 * spec.ncols, 3.1 * spec.nrows))
    flat = axes.ravel()
    for ax, panel in zip(flat, spec.panels, strict=False):
        for ln in panel.lines:
            x, y = envelope(ln.x, ln.y, PNG_POINTS)
            ax.plot(x, y, "--" if ln.dashed else "-", lw=1.2 if ln.dashed else 1.0,
                    label=ln.label, color=ln.color)
        if panel.heatmap is not None:
            h = panel.heatmap
            im = ax.pcolormesh(h.x, h.y, h.z, shading="auto", cmap="coolwarm")
            if h.zero_contour:
                ax.contour(h.x, h.y, h.z, levels=[0.0], colors="k")
            fig.colorbar(im, ax=ax, label=h.label)
        for xv in panel.vlines:
            ax.axvline(xv, color="r", lw=0.6)
        if panel.logy:
            ax.set_yscale("log")
        if panel.logx:
            ax.set_xscale("log")
        ax.set(title=panel.title, xlabel=panel.xlabel, ylabel=panel.ylabel)
        ax.grid(alpha=0.3)
        if len(panel.lines) > 1:
            ax.legend(fontsize=7)
    for ax in flat[len(spec.panels):]:
        ax.remove()
    fig.suptitle(spec.title)
    return fig


def save(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as an image (format from the suffix) and close it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


def save_spec(spec: FigureSpec, directory: Path) -> Path:
    """Draw ``spec`` and write it as ``directory/<name>.png``."""
    return save(to_matplotlib(spec), directory / f"{spec.name}.png")


# -- the former API (Result.plot) ----------------------------------------------------------------

def plot_comparison(results: Mapping[str, Result], *, title: str = "",
                    kinds: tuple[str, ...] = ("response", "error")) -> Figure:
    """One row per kind ("response", "error", "torque"), one column per joint."""
    build = {"response": response_figure, "error": error_figure, "torque": torque_figure}
    unknown = [k for k in kinds if k not in build]
    if unknown:
        raise ValueError(f"kinds: unknown kind(s) {unknown}; known: {list(build)}")
    panels = tuple(p for k in kinds for p in build[k](title, results).panels)
    return to_matplotlib(FigureSpec("comparison", title, panels))


def plot_result(res: Result, title: str = "") -> Figure:
    """Desired vs actual, error and torque per joint for one result."""
    return plot_comparison({"": res}, title=title, kinds=("response", "error", "torque"))


def plot_network(res: Result, delta: Any = None, title: str = "") -> Figure:
    """τ_NN per joint (with the true Δ from ``delta`` or ``res.delta``) and ‖W‖(t)."""
    if delta is not None:
        res = _WithDelta(res, delta)  # type: ignore[assignment]
    return to_matplotlib(network_figure(title, "", res))


class _WithDelta:
    def __init__(self, res: Result, delta: Any) -> None:
        self._res, self.delta = res, np.asarray(delta)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._res, name)


def plot_batch(batch: Any, metric: str = "rmse", title: str = "") -> Figure:
    """A histogram of ``metric`` per joint over a batch's rollouts that did not diverge (a
    :class:`~cyltrack.sim.result.BatchResult`), with the count that diverged in the title."""
    from cyltrack.sim.engine import BATCH_METRICS

    if metric not in BATCH_METRICS:
        raise ValueError(f"metric: must be one of {list(BATCH_METRICS)}, got {metric!r}")
    if batch.metrics is None:
        raise ValueError("plot: the batch kept no metrics; run it with save='metrics' or 'both'")
    ok = ~batch.diverged
    vals = batch.metrics[ok, BATCH_METRICS.index(metric), :]
    fig, axes = _pyplot().subplots(1, 3, figsize=(11, 3.2), constrained_layout=True)
    for j, ax in enumerate(axes):
        ax.hist(vals[:, j], bins=min(40, max(5, int(np.sqrt(max(len(vals), 1))))))
        ax.set_xlabel(f"{metric}, joint {j + 1}")
        ax.set_ylabel("rollouts")
    head = title or f"{metric} over {int(ok.sum())} rollouts"
    fig.suptitle(f"{head} ({int((~ok).sum())} diverged)")
    return fig
