"""Interactive (plotly) drawings of :class:`~cyltrack.report.figures.FigureSpec` s.

Traces are thinned to at most ``max_points`` samples by their envelope (each run of samples keeps
its first, last, smallest and largest, so peaks and chattering bands survive): a 5 s run at 1 ms
has 5001 samples per line, and 4 scenarios × 6 controllers × 9 panels of that would make the page
tens of megabytes. The PNGs are thinned the same way to ``figures.PNG_POINTS``, more than their
pixel columns. Lines are SVG scatter traces (not WebGL), so the page renders without a GPU.
"""

from __future__ import annotations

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


def to_plotly(spec: FigureSpec, max_points: int = MAX_POINTS) -> go.Figure:
    """One subplot per panel, one scatter trace per line (legend entries grouped by label)."""
    fig = make_subplots(rows=spec.nrows, cols=spec.ncols,
                        subplot_titles=[p.title for p in spec.panels],
                        horizontal_spacing=0.07, vertical_spacing=0.12)
    colours: dict[str, str] = {}
    shown: set[str] = set()
    for i, panel in enumerate(spec.panels):
        row, col = i // spec.ncols + 1, i % spec.ncols + 1
        for ln in panel.lines:
            colour = ln.color or colours.setdefault(ln.label,
                                                    PALETTE[len(colours) % len(PALETTE)])
            x, y = decimate(ln.x, ln.y, max_points)
            fig.add_trace(go.Scatter(x=x, y=y, mode="lines", name=ln.label,
                                     legendgroup=ln.label, showlegend=ln.label not in shown,
                                     line={"color": colour, "width": 1.3,
                                           "dash": "dash" if ln.dashed else "solid"}),
                          row=row, col=col)
            shown.add(ln.label)
        if panel.heatmap is not None:
            h = panel.heatmap
            fig.add_trace(go.Heatmap(x=h.x, y=h.y, z=h.z, colorscale="RdBu", reversescale=True,
                                     zmid=0.0, colorbar={"title": {"text": h.label}},
                                     name=h.label), row=row, col=col)
            if h.zero_contour:
                fig.add_trace(go.Contour(x=h.x, y=h.y, z=h.z, showscale=False,
                                         contours={"start": 0.0, "end": 0.0, "size": 1.0,
                                                   "coloring": "none"},
                                         line={"color": "black", "width": 1.5},
                                         name="λ_min = 0", showlegend=False),
                              row=row, col=col)
        for xv in panel.vlines:
            fig.add_vline(x=xv, line={"color": "red", "width": 0.8}, row=row, col=col)
        fig.update_xaxes(title_text=panel.xlabel, row=row, col=col,
                         type="log" if panel.logx else "linear")
        fig.update_yaxes(title_text=panel.ylabel, row=row, col=col,
                         type="log" if panel.logy else "linear")
    fig.update_layout(title={"text": spec.title}, height=330 * spec.nrows + 90,
                      margin={"l": 60, "r": 30, "t": 80, "b": 50}, template="plotly_white",
                      legend={"font": {"size": 10}})
    return fig


def to_div(spec: FigureSpec, max_points: int = MAX_POINTS) -> str:
    """The figure as an HTML ``<div>`` (no plotly.js: the page inlines it once)."""
    return to_plotly(spec, max_points).to_html(full_html=False, include_plotlyjs=False,
                                               div_id=f"fig-{spec.name}",
                                               config={"displaylogo": False,
                                                       "responsive": True})
