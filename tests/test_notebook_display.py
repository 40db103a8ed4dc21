"""Jupyter display: ``_repr_html_`` of a Result and of a BatchResult shows the run's
configuration, its divergence and its metrics, escaped."""

from __future__ import annotations

import dataclasses
from html.parser import HTMLParser

import numpy as np

import cyltrack as ct
from cyltrack.sim.engine import BATCH_METRICS


class Tables(HTMLParser):
    """Every table of a page as rows of cell texts; and the text outside tables."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: list[list[list[str]]] = []
        self.text: list[str] = []
        self._cell: list[str] | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self._cell = []

    def handle_endtag(self, tag: str) -> None:
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1][-1].append("".join(self._cell))
            self._cell = None

    def handle_data(self, data: str) -> None:
        (self._cell if self._cell is not None else self.text).append(data)


def parse(page: str) -> Tables:
    p = Tables()
    p.feed(page)
    return p


ARM = ct.CylindricalArm()
REF = ct.reference.Sinusoid(amplitude=(0.5, 0.1, 0.1), frequency=1.0, offset=(0, 0.375, 0.6))


def test_a_result_shows_its_configuration_and_metrics() -> None:
    res = ct.simulate(ARM.with_payload(1.0), ct.control.make("smc"), REF, 0.5, nominal=ARM)
    page = parse(res._repr_html_())
    config, metrics = page.tables
    settings = dict(row for row in config[1:])
    assert settings["controller"].startswith("smc (")
    assert "lam=(10, 10, 10)" in settings["controller"]
    assert settings["reference"].startswith("sinusoid (")
    assert settings["model is the plant"] == "False"
    assert settings["duration [s]"] == "0.5" and settings["control period [s]"] == "0.001"
    assert metrics[0] == ["metric (whole run)", "θ1", "q2", "q3", "unit"]
    expected = res.metrics()
    rows = {r[0]: r[1:4] for r in metrics[1:]}
    for name in ("rmse", "max_abs_error", "peak_tau", "chattering"):
        assert [float(x) for x in rows[name]] == [float(f"{v:.4g}") for v in expected[name]]
    assert rows["overshoot"] == ["—"] * 3  # NaN on a moving reference
    assert "diverged" not in "".join(page.text)


def test_a_diverged_result_says_when_and_where_and_values_are_escaped() -> None:
    ref = ct.reference.Constant(value=(1.0, 0.3, 0.4))
    res = ct.simulate(ARM, ct.control.make("pid"), ref, 1.0, q0=(0.0, 0.3, 0.4),
                      bounds={"q": 0.5})
    assert res.diverged and res.divergence is not None
    odd = dataclasses.replace(res, config={**res.config,
                                           "controller": {"name": "<b>law</b>", "gains": {}}})
    raw = odd._repr_html_()
    assert "<b>law</b>" not in raw and "&lt;b&gt;law&lt;/b&gt;" in raw
    text = "".join(parse(raw).text)
    assert res.divergence.message in text
    assert res.divergence.joint == 1 and "joint 1" in text


def test_a_batch_shows_quantiles_over_the_rollouts_that_did_not_diverge() -> None:
    rng = np.random.default_rng(1)
    plants = [ARM.perturbed(rng, 0.2) for _ in range(5)]
    batch = ct.simulate_batch(plants, ct.control.make("pid"), REF, 0.3, nominal=ARM)
    page = parse(batch._repr_html_())
    text = "".join(page.text)
    assert "5 rollouts" in text and "diverged: 0 of 5" in text
    metrics = page.tables[1]
    assert metrics[0][1:] == ["θ1", "q2", "q3"]
    rows = {r[0]: r[1:] for r in metrics[1:]}
    assert list(rows) == list(BATCH_METRICS)
    assert batch.metrics is not None
    k = BATCH_METRICS.index("rmse")
    for j in range(3):
        med, p95 = (float(x) for x in rows["rmse"][j].split(" / "))
        col = batch.metrics[:, k, j]
        assert med == float(f"{np.median(col):.4g}")
        assert p95 == float(f"{np.percentile(col, 95):.4g}")


def test_a_batch_whose_rollouts_diverged_says_so_and_shows_no_quantiles() -> None:
    ref = ct.reference.Constant(value=(1.0, 0.3, 0.4))
    batch = ct.simulate_batch([ARM, ARM.with_payload(1.0)], ct.control.make("pid"), ref, 1.0,
                              q0=(0.0, 0.3, 0.4), bounds={"q": 0.5})
    assert batch.diverged.all()
    page = parse(batch._repr_html_())
    text = "".join(page.text)
    first = batch.divergences[0][1]
    assert "diverged: 2 of 2" in text and f"(first: rollout 0, {first.message})" in text
    assert len(page.tables) == 1  # the configuration only: no rollout is left to summarise
