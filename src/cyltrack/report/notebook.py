"""Rich display in Jupyter: a compact HTML table of a run's configuration and metrics.

:class:`~cyltrack.sim.result.Result` and :class:`~cyltrack.sim.result.BatchResult` return these
from ``_repr_html_``, so a result left as the last expression of a notebook cell shows what was
run (controller and gains, reference, plant against model, period, disturbance, noise,
saturation, seed), whether it diverged (when, on which joint, why), and its metrics per joint:
a single run's :func:`cyltrack.metrics.summary` over the whole run, a batch's median and 95th
percentile over the rollouts that did not diverge, in the batch's metric window. Every value is
escaped (a user's law names itself).
"""

from __future__ import annotations

import html
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from cyltrack.sim.result import BatchResult, Result

#: joint column headers, in the order of q
JOINTS = ("θ1", "q2", "q3")
#: the single run's metrics shown (a subset of :data:`cyltrack.metrics.METRIC_NAMES`)
RESULT_METRICS = ("rmse", "max_abs_error", "iae", "settling_time", "overshoot",
                  "steady_state_error", "rms_tau", "peak_tau", "chattering")
#: the configuration keys shown, in order, with their labels
CONFIG_KEYS = (("controller", "controller"), ("reference", "reference"),
               ("model_is_plant", "model is the plant"), ("duration", "duration [s]"),
               ("dt_control", "control period [s]"), ("substeps", "RK4 substeps"),
               ("disturbance", "disturbance"), ("noise", "noise"),
               ("saturation", "saturation"), ("delay_steps", "delay [periods]"),
               ("seed", "seed"))
_STYLE = "border-collapse:collapse;font-size:0.9em;margin:0.3em 0"
_CELL = "padding:0.1em 0.6em;border-bottom:1px solid #ddd;text-align:left"


def _number(x: Any) -> str:
    """A compact number: 4 significant digits, '—' for NaN (a metric that does not apply)."""
    v = float(x)
    return "—" if not np.isfinite(v) else f"{v:.4g}"


def _brief(value: Any) -> str:
    """A configuration value in one short line: a law as its name and gains, a reference or a
    disturbance as its type and parameters, a list of numbers compactly."""
    if isinstance(value, Mapping):
        if "name" in value and "gains" in value:  # a controller's describe()
            return f"{value['name']} ({_brief(value['gains'])})"
        head = str(value.get("type", value.get("kind", "")))
        rest = ", ".join(f"{k}={_brief(v)}" for k, v in value.items() if k not in ("type", "kind"))
        return f"{head} ({rest})" if head and rest else head or rest
    if isinstance(value, str):
        return value
    if isinstance(value, Iterable):
        items = list(value)
        if not items:
            return "none"
        if all(isinstance(v, int | float | np.number) and not isinstance(v, bool)
               for v in items):
            return "(" + ", ".join(_number(v) for v in items) + ")"
        return "; ".join(_brief(v) for v in items)
    if isinstance(value, float):
        return _number(value)
    return "none" if value is None else str(value)


def _table(header: Iterable[str], rows: Iterable[Iterable[str]]) -> str:
    """An HTML table of already formatted (unescaped) strings."""
    head = "".join(f'<th style="{_CELL}">{html.escape(h)}</th>' for h in header)
    body = "".join("<tr>" + "".join(f'<td style="{_CELL}">{html.escape(c)}</td>' for c in row)
                   + "</tr>" for row in rows)
    return f'<table style="{_STYLE}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def _config_rows(config: Mapping[str, Any]) -> list[tuple[str, str]]:
    return [(label, _brief(config[key])) for key, label in CONFIG_KEYS if key in config]


def _title(kind: str, config: Mapping[str, Any]) -> str:
    ctrl = config.get("controller")
    name = ctrl.get("name", "?") if isinstance(ctrl, Mapping) else str(ctrl)
    return f"<p><b>{html.escape(kind)}</b>: {html.escape(name)}</p>"


def result_html(res: Result) -> str:
    """The HTML of a single run: its configuration, divergence and metrics per joint."""
    from cyltrack.metrics import UNITS

    parts = [_title(f"cyltrack Result, {len(res.t)} samples", res.config)]
    if res.divergence is not None:
        parts.append(f"<p><b>diverged</b>: {html.escape(res.divergence.message)}</p>")
    parts.append(_table(("setting", "value"), _config_rows(res.config)))
    if len(res.t) >= 2:
        m = res.metrics()
        rows = [(name, *(_number(x) for x in np.broadcast_to(m[name], 3)), UNITS[name])
                for name in RESULT_METRICS if name in m]
        parts.append(_table(("metric (whole run)", *JOINTS, "unit"), rows))
    return "<div>" + "".join(parts) + "</div>"


def batch_html(batch: BatchResult) -> str:
    """The HTML of a batch: its configuration, how many rollouts diverged, and each metric's
    median and 95th percentile per joint over the rollouts that did not."""
    from cyltrack.sim.engine import BATCH_METRICS

    n = len(batch)
    div = batch.divergences
    first = "" if not div else f" (first: rollout {div[0][0]}, {div[0][1].message})"
    parts = [_title(f"cyltrack BatchResult, {n} rollouts", batch.config),
             f"<p>diverged: {len(div)} of {n}{html.escape(first)}</p>",
             _table(("setting", "value"), _config_rows(batch.config))]
    ok = ~np.asarray(batch.diverged, dtype=bool)
    if batch.metrics is not None and ok.any():
        kept = batch.metrics[ok]
        med = np.median(kept, axis=0)
        p95 = np.percentile(kept, 95.0, axis=0)
        rows = [(name, *(f"{_number(a)} / {_number(b)}" for a, b in zip(med[k], p95[k],
                                                                       strict=True)))
                for k, name in enumerate(BATCH_METRICS)]
        parts.append(_table((f"median / p95 (t ≥ {batch.window_start:g} s)", *JOINTS), rows))
    return "<div>" + "".join(parts) + "</div>"
