"""Interactive (plotly) drawings of :class:`~cyltrack.report.figures.FigureSpec` s.

Traces are thinned to at most ``max_points`` samples by their envelope (each run of samples keeps
its first, last, smallest and largest, so peaks and chattering bands survive): a 5 s run at 1 ms
has 5001 samples per line, and 4 scenarios × 6 controllers × 9 panels of that would make the page
tens of megabytes. The PNGs are thinned the same way to ``figures.PNG_POINTS``, more than their
pixel columns. Lines are SVG scatter traces (not WebGL), so the page renders without a GPU.
"""

from __future__ import annotations

import base64
import copy
import functools
from typing import Any

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from cyltrack.report.figures import FigureSpec, envelope
from cyltrack.validation import FloatArray

MAX_POINTS = 800
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf")


def decimate(x: FloatArray, y: FloatArray, max_points: int = MAX_POINTS
             ) -> tuple[FloatArray, FloatArray]:
    """At most ``max_points`` samples that draw as the line does (:func:`~cyltrack.report.
    figures.envelope`: each run's first, last, smallest and largest), as float32 (7
    significant digits: more than a screen shows, half the bytes)."""
    xs, ys = envelope(x, y, max_points)
    return np.asarray(xs, dtype=np.float32), np.asarray(ys, dtype=np.float32)


def _axis(i: int) -> str:
    """The axis suffix of panel ``i`` (row-major, as ``make_subplots`` numbers them)."""
    return "" if i == 0 else str(i + 1)


def _typed(v: FloatArray) -> dict[str, str]:
    """A float array as plotly.js's typed-array spec (base64 float32), as plotly's own JSON
    encoder writes numpy arrays: a third of the decimal text."""
    a = np.ascontiguousarray(v, dtype=np.float32)
    out = {"dtype": "f4", "bdata": base64.b64encode(a.tobytes()).decode("ascii")}
    if a.ndim > 1:
        out["shape"] = ", ".join(str(n) for n in a.shape)
    return out


def figure_dict(spec: FigureSpec, max_points: int = MAX_POINTS, *, encode: bool = False
                ) -> dict[str, Any]:
    """The plotly figure of ``spec`` as plain data (``{"data": [...], "layout": {...}}``): one
    subplot per panel, one scatter trace per line, legend entries grouped by label.

    Built as dicts, not as validated ``graph_objects`` (the subplot grid alone is laid out by
    ``make_subplots``): validating every trace was most of a report's time (0.2-0.6 s a
    figure, measured on a loaded 2-vCPU Xeon), for data this function makes itself. ``encode``:
    arrays as plotly.js typed-array specs (for the page), else numpy arrays."""
    arr: Any = _typed if encode else (lambda v: v)
    layout = _grid(spec.nrows, spec.ncols, tuple(p.title for p in spec.panels))
    data: list[dict[str, Any]] = []
    shapes: list[dict[str, Any]] = []
    colours: dict[str, str] = {}
    shown: set[str] = set()
    for i, panel in enumerate(spec.panels):
        ax = _axis(i)
        ref = {"xaxis": f"x{ax}", "yaxis": f"y{ax}"}
        for ln in panel.lines:
            colour = ln.color or colours.setdefault(ln.label,
                                                    PALETTE[len(colours) % len(PALETTE)])
            x, y = decimate(ln.x, ln.y, max_points)
            data.append({"type": "scatter", "x": arr(x), "y": arr(y), "mode": "lines",
                         "name": ln.label,
                         "legendgroup": ln.label, "showlegend": ln.label not in shown,
                         "line": {"color": colour, "width": 1.3,
                                  "dash": "dash" if ln.dashed else "solid"}, **ref})
            shown.add(ln.label)
        if panel.heatmap is not None:
            h = panel.heatmap
            data.append({"type": "heatmap", "x": arr(h.x), "y": arr(h.y), "z": arr(h.z),
                         "colorscale": "RdBu", "reversescale": True, "zmid": 0.0,
                         "colorbar": {"title": {"text": h.label}}, "name": h.label, **ref})
            if h.zero_contour:
                data.append({"type": "contour", "x": arr(h.x), "y": arr(h.y), "z": arr(h.z),
                             "showscale": False,
                             "contours": {"start": 0.0, "end": 0.0, "size": 1.0,
                                          "coloring": "none"},
                             "line": {"color": "black", "width": 1.5}, "name": "λ_min = 0",
                             "showlegend": False, **ref})
        shapes += [{"type": "line", "x0": xv, "x1": xv, "xref": f"x{ax}", "y0": 0, "y1": 1,
                    "yref": f"y{ax} domain", "line": {"color": "red", "width": 0.8}}
                   for xv in panel.vlines]
        layout[f"xaxis{ax}"]["title"] = {"text": panel.xlabel}
        layout[f"xaxis{ax}"]["type"] = "log" if panel.logx else "linear"
        layout[f"yaxis{ax}"]["title"] = {"text": panel.ylabel}
        layout[f"yaxis{ax}"]["type"] = "log" if panel.logy else "linear"
    layout.update(title={"text": spec.title}, height=330 * spec.nrows + 90,
                  margin={"l": 60, "r": 30, "t": 80, "b": 50}, template=_template(),
                  legend={"font": {"size": 10}}, shapes=shapes)
    return {"data": data, "layout": layout}


@functools.lru_cache(maxsize=16)
def _grid_layout(nrows: int, ncols: int, n_titles: int) -> dict[str, Any]:
    titles = [f"title {i}" for i in range(n_titles)]
    return make_subplots(rows=nrows, cols=ncols, subplot_titles=titles,
                         horizontal_spacing=0.07, vertical_spacing=0.12).to_plotly_json()["layout"]


def _grid(nrows: int, ncols: int, titles: tuple[str, ...]) -> dict[str, Any]:
    """``make_subplots``' layout of an nrows × ncols grid with these subplot titles. The grid
    is laid out once per shape (``make_subplots`` took a third of a figure's time) and the
    titles, its annotations in panel order, put in a copy (an empty title has none, as in
    ``make_subplots``)."""
    layout = copy.deepcopy(_grid_layout(nrows, ncols, len(titles)))
    notes = layout.pop("annotations", [])
    kept = []
    for note, title in zip(notes, titles, strict=True):
        if title:
            note["text"] = title
            kept.append(note)
    if kept:
        layout["annotations"] = kept
    return layout


def _template() -> dict[str, Any]:
    import plotly.io as pio

    return pio.templates["plotly_white"].to_plotly_json()


def to_plotly(spec: FigureSpec, max_points: int = MAX_POINTS) -> go.Figure:
    """:func:`figure_dict` as a ``plotly.graph_objects.Figure`` (validated), for a notebook."""
    return go.Figure(figure_dict(spec, max_points))


def to_div(spec: FigureSpec, max_points: int = MAX_POINTS) -> str:
    """The figure as an HTML ``<div>`` (no plotly.js: the page inlines it once)."""
    import plotly.io as pio

    return pio.to_html(figure_dict(spec, max_points, encode=True), full_html=False,
                       include_plotlyjs=False, div_id=f"fig-{spec.name}", validate=False,
                       config={"displaylogo": False, "responsive": True})
