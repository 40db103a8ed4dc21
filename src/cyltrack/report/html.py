"""``report.html``: one self-contained page (jinja2 + plotly) with every figure interactive, the
metrics and claims tables and the audit. plotly.js is inlined once in the page's head (no CDN,
no network: it opens offline); each figure is a ``<div class="figure">`` holding a plotly graph.

The page counts its own JavaScript errors (uncaught errors and ``console.error`` calls) into the
``data-js-errors`` attribute of ``<html>`` and shows a banner if any occur: a broken page says
so.
"""

from __future__ import annotations

import base64
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import jinja2
import markupsafe
import numpy as np
import pandas as pd
from plotly.offline import get_plotlyjs

from cyltrack.report.figures import FigureSpec
from cyltrack.report.interactive import to_div
from cyltrack.report.tables import Claim


@dataclass(frozen=True)
class Section:
    """One scenario's part of the page."""

    id: str
    description: str
    figures: Sequence[FigureSpec]
    metrics: pd.DataFrame
    #: the runs' robustness conditions (cyltrack.margins.frame); None or empty: no section
    margins: pd.DataFrame | None = None


@dataclass(frozen=True)
class TunedSection:
    """The tuned gains shipped for a scenario: where they come from (``provenance``), the
    benchmark's league (held-out means, ratios with their intervals) and its Pareto fronts."""

    id: str
    provenance: str
    league: pd.DataFrame
    fronts: FigureSpec


#: the league's columns the page shows
LEAGUE_COLUMNS = ("controller", "kept", "heldout_mean", "ratio", "ci_low", "ci_high", "verdict",
                  "diverged", "within_bounds", "defaults_mean", "defaults_better")


@dataclass(frozen=True)
class PrintSection:
    """The demo print's part of the page: a table and images (PNG, GIF) embedded as data."""

    source: str
    description: str
    table: pd.DataFrame
    images: Sequence[Path]


TEMPLATE = """<!DOCTYPE html>
<html lang="en" data-js-errors="0">
<head>
<meta charset="utf-8">
<title>{{ title }}</title>
<script>
(function () {
  var n = 0;
  function bump(msg) {
    n += 1;
    document.documentElement.setAttribute("data-js-errors", String(n));
    var b = document.getElementById("js-errors");
    if (b) { b.hidden = false; b.textContent = n + " JavaScript error(s): " + msg; }
  }
  window.addEventListener("error", function (e) { bump(e.message); });
  var orig = console.error;
  console.error = function () { bump(Array.prototype.join.call(arguments, " "));
                                return orig.apply(console, arguments); };
})();
</script>
<script type="text/javascript">{{ plotlyjs }}</script>
<style>
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 1400px; color: #222; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.5em 0 1.5em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.5em; text-align: right; }
th { background: #f3f3f3; } td:first-child, th:first-child { text-align: left; }
.claims td, .claims th { text-align: left; } .figure { margin: 1em 0; }
#js-errors { background: #fdd; border: 1px solid #c00; padding: 0.5em; }
nav a { margin-right: 1em; } code { background: #f5f5f5; }
</style>
</head>
<body>
<div id="js-errors" hidden></div>
<h1>{{ title }}</h1>
<p>cyltrack {{ version }} · {{ command }} · controllers: {{ controllers|join(", ") }}</p>
<nav><a href="#claims">claims</a>{% for s in sections %}<a href="#{{ s.anchor }}">{{ s.id }}</a>
{% endfor %}{% if tuned %}<a href="#tuned">tuned gains</a>{% endif %}
{% if printing %}<a href="#print">print</a>{% endif %}<a href="#metrics">metrics</a>
{% if audit_table %}<a href="#audit">audit</a>{% endif %}
</nav>
<section id="claims">
<h2>The paper's claims beside what was measured</h2>
{% if claims %}
<p>Each claim judged with the laws' defaults and with the tuned gains shipped for the scenario
(see <a href="#tuned">tuned gains</a>); <em>ratio</em> with its 95 % interval (BCa bootstrap;
Clopper–Pearson for a rate).</p>
<table class="claims" id="claims-table"><thead><tr><th>claim</th><th>gains</th>
<th>ratio [95 % CI]</th><th>measured</th><th>verdict</th></tr></thead><tbody>
{% for c in claims %}<tr data-gains="{{ c.gains }}"><td>{{ c.claim }}</td><td>{{ c.gains }}</td>
<td>{{ "%.3g"|format(c.ratio) }} [{{ "%.3g"|format(c.ci_low) }}, {{ "%.3g"|format(c.ci_high) }}]
</td><td>{{ c.measured }}</td><td>{{ c.verdict }}</td></tr>
{% endfor %}</tbody></table>
{% else %}<p>No claim of the paper concerns these scenarios and controllers.</p>{% endif %}
</section>
{% for s in sections %}
<section id="{{ s.anchor }}" class="scenario">
<h2>{{ s.id }}</h2>
<p>{{ s.description }}</p>
{% for f in s.figures %}<div class="figure" data-name="{{ f.name }}">{{ f.div }}</div>
{% endfor %}
<h3>metrics</h3>
{{ s.table }}
{% if s.margins %}<h3>robustness conditions</h3>
<p>Each law's stated condition per joint over the scenario's window, from the true lumped
uncertainty Δ of the run (<code>cyltrack.margins</code>): where <em>holds</em> is false the
law's convergence guarantee does not cover this run.</p>
{{ s.margins }}{% endif %}
</section>
{% endfor %}
{% if tuned %}
<section id="tuned">
<h2>The tuned gains</h2>
<p>Each law's gains kept by <code>cyltrack benchmark</code> on the scenario and shipped with
cyltrack (<code>cyltrack.sweep.benchmark.shipped_gains</code>): held-out means with the paired
ratio to the league's reference and its 95 % BCa interval, and each law's non-dominated trials
(objective against chattering and against energy).</p>
{% for t in tuned %}<h3>{{ t.id }}</h3>
<p>{{ t.provenance }}</p>
{{ t.league }}
<div class="figure" data-name="{{ t.name }}">{{ t.div }}</div>
{% endfor %}
</section>
{% endif %}
{% if printing %}
<section id="print">
<h2>Printing with the arm: {{ printing.source }}</h2>
<p>{{ printing.description }}</p>
{{ printing.table }}
{% for im in printing.images %}<div class="image" data-name="{{ im.name }}"><img alt="{{ im.name }}"
 src="{{ im.src }}" style="max-width: 100%"></div>
{% endfor %}
</section>
{% endif %}
<section id="metrics">
<h2>All metrics</h2>
<p>One row per scenario × controller × joint; SI units, overshoot in %, settling time empty
where the error never settles. Also in <code>metrics.csv</code>.</p>
{{ metrics_table }}
</section>
{% if audit_table %}
<section id="audit">
<h2>Audit of the printed model and laws</h2>
{{ audit_table }}
{% for f in audit_figures %}<div class="figure" data-name="{{ f.name }}">{{ f.div }}</div>
{% endfor %}
</section>
{% endif %}
</body>
</html>
"""


def _cell(v: object) -> str:
    """A table cell's text: floats to 4 significant digits, missing values (NaN, None) blank."""
    if v is None or (isinstance(v, float | np.floating) and math.isnan(v)):
        return ""
    if isinstance(v, float | np.floating):
        return f"{v:.4g}"
    return str(v)


def _table(df: pd.DataFrame, table_id: str) -> str:
    """``df`` as an HTML table (what ``DataFrame.to_html(index=False)`` writes, with the cells
    of :func:`_cell`, escaped), built directly: pandas' writer took 10 ms a table."""
    esc = markupsafe.escape
    head = "".join(f"<th>{esc(str(c))}</th>" for c in df.columns)
    body = "\n".join("<tr>" + "".join(f"<td>{esc(_cell(v))}</td>" for v in row) + "</tr>"
                     for row in df.itertuples(index=False, name=None))
    return (f'<table class="dataframe data" id="{esc(table_id)}">\n<thead>\n'
            f'<tr style="text-align: right;">{head}</tr>\n</thead>\n<tbody>\n{body}\n'
            f"</tbody>\n</table>")


@functools.cache
def _plotly_js() -> str:
    """plotly.js, inlined in every page (4.6 MB, read from plotly's package once a process)."""
    return get_plotlyjs()


@functools.cache
def _template() -> jinja2.Template:
    # compiling the template is a third of render's time; it never changes within a process
    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined)
    return env.from_string(TEMPLATE)


def render(*, title: str, version: str, command: str, controllers: Sequence[str],
           claims: Sequence[Claim], sections: Sequence[Section], metrics: pd.DataFrame,
           audit_table: pd.DataFrame | None = None,
           audit_figures: Sequence[FigureSpec] = (),
           printing: PrintSection | None = None,
           tuned: Sequence[TunedSection] = ()) -> str:
    """The page as a string."""
    tpl = _template()
    secs = []
    for k, s in enumerate(sections):
        anchor = f"scenario-{k + 1}"
        secs.append({"id": s.id, "anchor": anchor, "description": s.description,
                     "figures": [{"name": f.name, "div": markupsafe.Markup(
                         to_div(f))} for f in s.figures],
                     "table": markupsafe.Markup(
                         _table(s.metrics, f"metrics-{anchor}")),
                     "margins": (markupsafe.Markup(
                         _table(s.margins, f"margins-{anchor}"))
                         if s.margins is not None and len(s.margins) else None)})
    markup = markupsafe.Markup
    return tpl.render(
        title=title, version=version, command=command, controllers=list(controllers),
        plotlyjs=markup(_plotly_js()), claims=claims, sections=secs,
        metrics_table=markup(_table(metrics, "metrics-table")),
        audit_table=None if audit_table is None else markup(_table(audit_table, "audit-table")),
        audit_figures=[{"name": f.name, "div": markup(to_div(f))} for f in audit_figures],
        tuned=[{"id": t.id, "provenance": t.provenance, "name": t.fronts.name,
                "league": markup(_table(t.league[[c for c in LEAGUE_COLUMNS
                                                  if c in t.league.columns]],
                                        f"league-{k + 1}")),
                "div": markup(to_div(t.fronts))} for k, t in enumerate(tuned)],
        printing=None if printing is None else {
            "source": printing.source, "description": printing.description,
            "table": markup(_table(printing.table, "print-table")),
            "images": [{"name": p.name, "src": _data_uri(p)} for p in printing.images]})


def _data_uri(path: Path) -> str:
    """The file inlined as a data: URI, so the page stays one self-contained file."""
    mime = {".png": "image/png", ".gif": "image/gif"}.get(path.suffix.lower())
    if mime is None:
        raise ValueError(f"printing.images: {path.name}: only PNG and GIF are embedded")
    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def write(path: Path, **kwargs: object) -> Path:
    """Render (see :func:`render`) and write the page."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(render(**kwargs), encoding="utf-8")  # type: ignore[arg-type]
    return path
