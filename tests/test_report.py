"""The report layer by structure (panels, axes, lines, labels, traces; no pixels), its tables and
claims, and report.html opened in headless Chromium: every figure rendered, every table present,
no console errors."""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from cyltrack import scenarios
from cyltrack.cli import app
from cyltrack.metrics import METRIC_NAMES
from cyltrack.report import figures, interactive, tables
from cyltrack.sim.result import Result


@pytest.fixture(scope="module")
def results() -> dict[str, Result]:
    sc = scenarios.get("paper/constant@1").with_duration(0.05)
    return {"asmc-nn": sc.simulate("asmc-nn"), "smc": sc.simulate("smc")}


def test_response_figure_structure(results: dict[str, Result]) -> None:
    spec = figures.response_figure("paper/constant@1", results)
    assert spec.name == "paper_constant-v1_response" and len(spec.panels) == 3
    for j, panel in enumerate(spec.panels):
        assert [ln.label for ln in panel.lines] == ["desired", "asmc-nn", "smc"]
        assert panel.lines[0].dashed and panel.ylabel == figures.JOINTS[j]
        np.testing.assert_array_equal(panel.lines[2].y, results["smc"].q[:, j])
    fig = figures.to_matplotlib(spec)
    axes = fig.get_axes()
    assert len(axes) == 3
    for j, ax in enumerate(axes):
        assert len(ax.get_lines()) == 3
        assert ax.get_xlabel() == "t [s]" and ax.get_ylabel() == figures.JOINTS[j]
        assert [t.get_text() for t in ax.get_legend().get_texts()] == ["desired", "asmc-nn",
                                                                       "smc"]
    assert fig.get_suptitle() == "paper/constant@1: joint responses"


def test_error_and_torque_figures(results: dict[str, Result]) -> None:
    for build, attr, labels in ((figures.error_figure, "e", figures.ERRORS),
                                (figures.torque_figure, "tau", figures.TORQUES)):
        spec = build("paper/constant@1", results)
        fig = figures.to_matplotlib(spec)
        for j, ax in enumerate(fig.get_axes()):
            assert len(ax.get_lines()) == 2 and ax.get_ylabel() == labels[j]
            np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(),
                                          getattr(results["asmc-nn"], attr)[:, j])


def test_network_figure_plots_delta_when_known(results: dict[str, Result]) -> None:
    res = results["asmc-nn"]
    spec = figures.network_figure("x", "asmc-nn", res)
    fig = figures.to_matplotlib(spec)
    axes = fig.get_axes()
    assert len(axes) == 4 and axes[3].get_ylabel() == "‖W‖_F"
    n_joint_lines = 2 if getattr(res, "delta", None) is not None else 1
    assert [len(ax.get_lines()) for ax in axes] == [n_joint_lines] * 3 + [1]
    with_delta = figures._WithDelta(res, np.ones((res.t.shape[0], 3)))
    spec2 = figures.network_figure("x", "asmc-nn", with_delta)  # type: ignore[arg-type]
    assert spec2.meta["delta"] and [ln.label for ln in spec2.panels[0].lines] == ["τ_NN",
                                                                                  "Δ (true)"]
    with pytest.raises(ValueError, match="reports no network"):
        figures.network_figure("x", "smc", results["smc"])


def test_audit_figures() -> None:
    t = np.linspace(0, 1, 11)
    grid = np.linspace(0, 1, 4)
    spec = figures.audit_model_figure(t, t - 0.5, [0.5], grid, grid, np.outer(grid, grid) - 0.3)
    fig = figures.to_matplotlib(spec)
    assert len(fig.get_axes()) == 3   # two panels and the heatmap's colourbar
    assert fig.get_axes()[0].get_ylabel() == "det A"
    assert fig.get_axes()[1].get_xlabel() == "q3 [m]"


@pytest.mark.parametrize("titles", [("a", "b", "c", "d", "e"), ("a", "", "c"), ("", "")])
def test_the_cached_grid_is_make_subplots_layout(titles: tuple[str, ...]) -> None:
    from plotly.subplots import make_subplots

    for nrows, ncols in ((2, 3), (1, 3)):
        if len(titles) > nrows * ncols:
            continue
        want = make_subplots(rows=nrows, cols=ncols, subplot_titles=list(titles),
                             horizontal_spacing=0.07, vertical_spacing=0.12
                             ).to_plotly_json()["layout"]
        assert interactive._grid(nrows, ncols, titles) == want
        assert interactive._grid(nrows, ncols, titles) == want  # the cached copy is untouched


def test_plotly_traces_follow_the_spec(results: dict[str, Result]) -> None:
    spec = figures.response_figure("paper/constant@1", results)
    fig = interactive.to_plotly(spec)
    assert len(fig.data) == sum(len(p.lines) for p in spec.panels) == 9
    assert sum(bool(tr.showlegend) for tr in fig.data) == 3   # one legend entry per label
    assert fig.layout.xaxis.title.text == "t [s]" and fig.layout.yaxis3.title.text == "q3 [m]"


def test_decimate_keeps_ends_and_bounds_points() -> None:
    x = np.arange(5001.0)
    xs, ys = interactive.decimate(x, 2 * x, 800)
    assert len(xs) <= 801 and xs[0] == 0 and xs[-1] == 5000
    np.testing.assert_array_equal(ys, 2 * xs)
    assert len(interactive.decimate(x[:10], x[:10], 800)[0]) == 10


def test_the_envelope_keeps_peaks_and_a_chattering_band() -> None:
    # a slow sine plus ±1 chattering every other sample, and one spike: every-k-th thinning
    # with an even k would keep only one side of the band and miss the spike
    n = 20001
    x = np.arange(n) * 1e-3
    y = np.sin(x) + np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    y[12345] = 50.0
    xs, ys = figures.envelope(x, y, 2400)
    assert len(xs) <= 2400 + 1 and xs[0] == x[0] and xs[-1] == x[-1]
    assert np.all(np.diff(xs) > 0)  # in order, no sample twice
    assert ys.max() == 50.0 and ys.min() == y.min()
    # in every run both sides of the band are kept
    bins = 600
    w = -(-n // bins)
    for b in range(0, -(-n // w), 37):  # the runs that hold samples
        sel = (xs >= x[b * w]) & (xs <= x[min(n - 1, b * w + w - 1)])
        assert ys[sel].max() - ys[sel].min() > 1.5
    # each kept sample is a sample of the line
    np.testing.assert_array_equal(ys, y[np.searchsorted(x, xs)])


def _frame(ratios: dict[str, float]) -> pd.DataFrame:
    rows = []
    for ctrl, r in (("asmc-nn", 1.0), *ratios.items()):
        m = {k: np.full(3, 0.1 * r) for k in METRIC_NAMES}
        rows += tables.rows("paper/sinusoid@1", ctrl, m, False)
    return tables.frame(rows)


class _Sc:
    """What tables.claims reads of a scenario."""

    metrics_window = (1.0, 5.0)
    duration = 5.0
    metrics_resolution = (1e-5, 1e-6, 1e-6)


def _paired(scale: dict[str, tuple[float, float]], base: float = 1e-3, n: int = 30,
            diverged: tuple[int, ...] = ()) -> pd.DataFrame:
    """Paired per-draw metrics: asmc-nn's RMSE lognormal around ``base``, each other law's
    ``factor`` times it, times lognormal noise of the given spread."""
    rng = np.random.default_rng(0)
    a = base * np.exp(rng.normal(0.0, 0.5, n))
    recs = []
    for ctrl, (factor, spread) in (("asmc-nn", (1.0, 0.0)), *scale.items()):
        r = a * factor * np.exp(rng.normal(0.0, spread, n)) if spread else a * factor
        for i in range(n):
            for j in (1, 2, 3):
                m = {k: 1.0 for k in METRIC_NAMES}
                m["rmse"] = float(r[i])
                m["saturation_fraction"] = math.nan
                recs.append({"controller": ctrl, "sample": i, "joint": j, **m,
                             "diverged": ctrl == "smc" and i in diverged})
    return pd.DataFrame(recs)


def test_claim_verdicts_from_paired_samples() -> None:
    pm = _paired({"smc": (1.2, 0.05), "fsmc": (1.0, 0.3)})
    got = tables.claims({"paper/sinusoid@1": (_Sc(), pm)})
    assert len(got) == 6  # two laws × three joints
    by = {(c.controller_b, c.claim[-2:]): c for c in got}
    assert {by["smc", j].verdict for j in ("θ1", "q2", "q3")} == {"holds"}
    assert {by["fsmc", j].verdict for j in ("θ1", "q2", "q3")} == {"no significant difference"}
    c = by["smc", "q2"]
    a = pm[(pm.controller == "asmc-nn") & (pm.joint == 2)].rmse.to_numpy()
    b = pm[(pm.controller == "smc") & (pm.joint == 2)].rmse.to_numpy()
    assert c.n == 30 and c.ratio == pytest.approx(b.mean() / a.mean(), rel=1e-12)
    assert c.ci_low > 1.0 and c.window == "[1, 5] s"
    assert "saturated n/a" in c.measured
    # B lower: does not hold; everything under the encoder floor: below resolution
    (c,) = [x for x in tables.claims({"paper/sinusoid@1": (_Sc(), _paired({"smc": (0.8, 0.05)}))})
            if x.claim.endswith("q3")]
    assert c.verdict == "does not hold"
    tiny = tables.claims({"paper/sinusoid@1": (_Sc(), _paired({"smc": (1.5, 0.05)}, 1e-7))})
    assert {c.verdict for c in tiny if not c.claim.endswith("θ1")} == {"below resolution"}
    assert tables.claims({"paper/sinusoid@1": (_Sc(), _paired({"pid": (2.0, 0.1)}))}) == []
    assert "No claim of the paper" in tables.claims_markdown([])


def test_diverged_pairs_are_left_out_and_counted() -> None:
    pm = _paired({"smc": (1.2, 0.05)}, diverged=(3, 7))
    c = tables.claims({"paper/sinusoid@1": (_Sc(), pm)})[0]
    assert c.n == 28 and c.diverged_b == (2, 30) and c.diverged_a == (0, 30)
    div = tables.divergence_frame({"paper/sinusoid@1": (_Sc(), pm)}).set_index("controller")
    assert div.loc["smc", "diverged"] == 2 and div.loc["asmc-nn", "diverged"] == 0
    assert 0 < div.loc["smc", "ci_low"] < 2 / 30 < div.loc["smc", "ci_high"]
    frame = tables.claims_frame([c])
    assert list(frame.columns) == list(tables.CLAIM_COLUMNS)


def test_tuned_section_shows_the_league_and_the_pareto_fronts() -> None:
    from cyltrack.report import figures, html

    fronts = pd.DataFrame({"controller": ["smc", "smc", "pid", "smc", "pid"],
                           "axis": ["chattering", "chattering", "chattering", "energy",
                                    "energy"],
                           "x": [0.1, 0.3, 0.2, 0.05, 0.5], "y": [0.02, 0.01, 0.03, 0.02,
                                                                 0.03]})
    spec = figures.pareto_figure("paper/sinusoid@1", fronts)
    assert spec.name == "paper_sinusoid-v1_pareto" and len(spec.panels) == 2
    smc = spec.panels[0].lines[0]
    # a step line through (0.1, 0.02) and (0.3, 0.01): the first value holds until the next x
    assert smc.label == "smc" and list(smc.x) == [0.1, 0.3, 0.3]
    assert list(smc.y) == [0.02, 0.02, 0.01]
    assert spec.panels[0].logx and spec.panels[0].logy
    league = pd.DataFrame({"controller": ["smc"], "kept": ["r1"], "heldout_mean": [0.01],
                           "ratio": [1.0], "ci_low": [float("nan")], "ci_high": [float("nan")],
                           "verdict": ["reference"], "extra": [3]})
    page = html.render(title="t", version="v", command="c", controllers=["smc"], claims=[],
                       sections=[], metrics=_frame({"smc": 2.0}),
                       tuned=[html.TunedSection("paper/sinusoid@1", "budget: …", league, spec)])
    assert 'id="league-1"' in page and 'data-name="paper_sinusoid-v1_pareto"' in page
    part = page.split('<section id="tuned">')[1].split("</section>")[0]
    assert "extra" not in part and "budget: …" in part


def test_markdown_table() -> None:
    df = _frame({"smc": 2.0})
    md = tables.markdown(df).splitlines()
    assert md[0] == "| " + " | ".join(tables.MD_COLUMNS) + " |"
    assert len(md) == 2 + 6
    assert md[2].startswith("| paper/sinusoid@1 | asmc-nn | 1 | 0.1 |")


# -- report.html in a browser -------------------------------------------------------------------

CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if os.path.exists("/usr/bin/chromium")
                                        else None)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--enable-logging=stderr", "--v=0", "--virtual-time-budget=10000"]


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("report")
    res = CliRunner().invoke(app, ["run", "paper/disturbance", "--controller", "asmc-nn",
                                   "--controller", "smc", "--duration", "0.6", "--out",
                                   str(out), "--audit", "--samples", "5"])
    assert res.exit_code == 0, res.output
    return out / "report.html"


def test_report_html_is_self_contained(report: Path) -> None:
    text = report.read_text()
    assert not re.search(r"<script[^>]+src=", text)      # no external script (no CDN)
    head = text.split("</head>")[0]
    assert "plotly.js v" in head and len(head) > 1_000_000   # plotly.js inlined in the page
    # 4 scenario figures, the shipped tuned gains' Pareto fronts, 2 audit
    assert text.count('class="figure"') == 4 + 1 + 2
    assert 'data-gains="tuned"' in text and 'data-gains="defaults"' in text


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (.ci/run "
                                             "installs it); the page cannot be opened headless")
def test_report_renders_in_chromium_without_console_errors(report: Path,
                                                           tmp_path: Path) -> None:
    assert CHROMIUM is not None
    proc = subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={tmp_path / 'profile'}",
                           "--dump-dom", report.as_uri()], capture_output=True, text=True,
                          timeout=120)
    dom = proc.stdout
    assert proc.returncode == 0 and "</html>" in dom, proc.stderr[-2000:]
    console = [ln for ln in proc.stderr.splitlines() if ":CONSOLE" in ln]
    assert console == []
    assert 'data-js-errors="0"' in dom
    # every figure rendered by plotly: its div holds plotly's SVG
    blocks = re.split(r'<div class="figure" data-name="', dom)[1:]
    names = [b.split('"', 1)[0] for b in blocks]
    assert names == ["paper_disturbance-v1_response", "paper_disturbance-v1_error",
                     "paper_disturbance-v1_torque", "paper_disturbance-v1_network_asmc-nn",
                     "paper_disturbance-v1_pareto", "audit_printed_model",
                     "audit_printed_laws"]
    for name, block in zip(names, blocks, strict=True):
        assert 'class="main-svg"' in block, name
        assert "scatterlayer" in block, name
    for table_id in ("claims-table", "metrics-scenario-1", "league-1", "metrics-table",
                     "audit-table"):
        assert f'id="{table_id}"' in dom, table_id
    metrics_table = dom.split('id="metrics-table"')[1].split("</table>")[0]
    assert metrics_table.count("<tr") == 1 + 2 * 3      # header + controllers × joints
