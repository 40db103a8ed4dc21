"""``cyltrack benchmark``: equal budgets, paired held-out league, resume, gains TOML, CLI."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from cyltrack import control, scenarios
from cyltrack.stats import VERDICTS
from cyltrack.sweep import benchmark as bm
from cyltrack.sweep import tuning
from test_sweep import SmallScenario

SC = SmallScenario(duration=0.3, metrics_window=(0.1, 0.3))
BUDGET = bm.Budget(trials=2, mc=2, seeds=2, holdout=3)
KW: dict[str, Any] = {"controllers": ["smc", "pid"], "budget": BUDGET, "vary": "mass=0.2",
                      "seed": 3, "workers": 1}
FILES = ("league.csv", "league.md", "robustness.csv", "trials.csv", "gains.toml")


class Stop:
    """A progress hook that interrupts the run at its ``at``-th call of kind ``kind``."""

    def __init__(self, kind: str, at: int) -> None:
        self.kind, self.at, self.calls = kind, at, 0

    def __call__(self, kind: str, key: str, done: int, total: int) -> None:
        if kind == self.kind:
            self.calls += 1
            if self.calls == self.at:
                raise KeyboardInterrupt


def test_an_interrupted_benchmark_resumes_to_the_uninterrupted_result(tmp_path: Path) -> None:
    whole = bm.benchmark(SC, out=tmp_path / "a", **KW)
    b = tmp_path / "b"
    # interrupted during the studies (after the first trial), then during the evaluations
    with pytest.raises(KeyboardInterrupt):
        bm.benchmark(SC, out=b, progress=Stop("trials", 3), **KW)
    assert not (b / "league.csv").exists()
    with pytest.raises(KeyboardInterrupt):
        bm.benchmark(SC, out=b, progress=Stop("evaluations", 3), **KW)
    assert len(list((b / "studies").glob("*/r*.json"))) == 4
    assert 0 < len(list((b / "eval").glob("*/*.parquet"))) < 2 * (2 + 1 + 8)
    resumed = bm.benchmark(SC, out=b, **KW)
    for name in FILES:
        assert (b / name).read_text() == (tmp_path / "a" / name).read_text(), name
    pd.testing.assert_frame_equal(resumed.league, whole.league)
    assert (tmp_path / "a" / "figures" / "pareto_chattering.png").stat().st_size > 0
    assert (tmp_path / "a" / "figures" / "pareto_energy.png").stat().st_size > 0
    with pytest.raises(ValueError, match="out: .* other settings \\(budget"):
        bm.benchmark(SC, out=b, **{**KW, "budget": bm.Budget(trials=3, mc=2, seeds=2,
                                                             holdout=3)})


def test_league_is_paired_against_the_reference_on_the_same_held_out_plants(
        tmp_path: Path) -> None:
    res = bm.benchmark(SC, out=tmp_path, **KW)
    lg = res.league.set_index("controller")
    assert set(lg.index) == {"smc", "pid"}
    ref, other = res.reference, ({"smc", "pid"} - {res.reference}).pop()
    assert lg.loc[ref, "verdict"] == "reference" and lg.loc[ref, "ratio"] == 1.0
    assert lg.loc[other, "verdict"] in VERDICTS
    # the ratio, recomputed from the per-rollout files: mean(other) / mean(reference)
    dt0 = 1e-3
    def label(n: str) -> str:
        k = str(lg.loc[n, "kept"])
        return f"r{tuning.choose(res.studies[n]).replicate}" if k == "none" else k

    a = res.evaluations[(ref, label(ref), dt0, 0)]
    b = res.evaluations[(other, label(other), dt0, 0)]
    assert len(a) == len(b) == 3
    ok = ~a.diverged & ~b.diverged
    assert lg.loc[other, "ratio"] == pytest.approx(b.value[ok].mean() / a.value[ok].mean(),
                                                   rel=1e-12)
    assert lg.loc[other, "ci_low"] <= lg.loc[other, "ratio"] <= lg.loc[other, "ci_high"]
    # the robustness grid: every law at every (dt, delay), the nominal one equal to the league
    rob = res.robustness
    assert rob is not None and len(rob) == 2 * 9
    nom = rob[(rob.dt_ms == 1.0) & (rob.delay == 0)].set_index("controller")
    for n in ("smc", "pid"):
        assert nom.loc[n, "mean"] == lg.loc[n, "heldout_mean"]
        assert nom.loc[n, "vs_nominal"] == pytest.approx(1.0, rel=1e-12)
    # the same held-out plants for every law: pid's defaults and smc's defaults see the same
    # draws as a direct evaluation of holdout_seed(3)
    s = tuning.setup(SC, "pid", mc=2, vary="mass=0.2", seed=3)
    direct = s.evaluate(s.base, tuning.draws(SC, s.spec, tuning.holdout_seed(3), 3))
    np.testing.assert_array_equal(res.evaluations[("pid", "defaults", dt0, 0)].tip, direct.tip)
    assert lg.loc["pid", "defaults_mean"] == pytest.approx(float(direct.tip.mean()), rel=1e-12)
    assert res.budget == BUDGET


def test_gains_toml_round_trips_through_control_make_and_a_scenario_file(
        tmp_path: Path) -> None:
    res = bm.benchmark(SC, out=tmp_path, robustness=False, plots=False,
                       **{**KW, "budget": bm.Budget(trials=1, mc=2, seeds=1, holdout=2)})
    text = (tmp_path / "gains.toml").read_text()
    loaded = bm.load_gains(tmp_path / "gains.toml")
    assert loaded == res.gains
    for name, g in loaded.items():
        assert control.make(name, **g).gains == control.make(name, **res.gains[name]).gains
    assert "budget: 1 studies x 1 trials x 2 tuning plants" in text
    path = tmp_path / "sc.toml"
    path.write_text('description = "gains from a benchmark"\nduration = 0.1\n'
                    '[reference]\nkind = "constant"\nvalue = [0.0, 0.4, 0.6]\n\n' + text)
    sc = scenarios.load(path)
    for name, g in res.gains.items():
        assert sc.controller(name).gains == control.make(name, **g).gains


def test_no_returned_gain_set_breaks_a_bound_on_the_held_out_plants(tmp_path: Path) -> None:
    # a joint-3 peak bound between the defaults' peaks on different plants: some sets pass on
    # the tuning plants and break it on a held-out plant
    s = tuning.setup(SC, "smc", mc=8, vary="mass=0.3,payload=0:2", seed=3)
    peaks = s.evaluate(s.base).peak[:, 2]
    cons = tuning.Constraints(tau_max=(math.inf, math.inf, float(np.median(peaks))),
                              tv_max=math.inf, peak_from=0.05)
    res = bm.benchmark(SC, out=tmp_path, robustness=False, plots=False, constraints=cons,
                       **{**KW, "vary": "mass=0.3,payload=0:2",
                          "budget": bm.Budget(trials=4, mc=2, seeds=2, holdout=6)})
    lg = res.league.set_index("controller")
    assert res.limits.peak_from == 0.05 and res.gains
    heldout = tuning.draws(SC, s.spec, tuning.holdout_seed(3), 6)
    for n in ("smc", "pid"):
        if n not in res.gains:
            assert lg.loc[n, "kept"] == "none"
            continue
        # judged again here, directly on the held-out plants
        judge = tuning.setup(SC, n, mc=2, vary="mass=0.3,payload=0:2", seed=3,
                             constraints=cons)
        ev = judge.evaluate(res.gains[n], heldout)
        assert ev.feasible(res.limits), n
        assert ev.peak[:, 2].max() <= res.limits.tau_max[2]
    text = (tmp_path / "gains.toml").read_text()
    assert "from t = 0.05 s on" in text
    assert set(bm.load_gains(tmp_path / "gains.toml")) == set(res.gains)


def test_fronts_are_the_non_dominated_trials_of_each_law() -> None:
    rng = np.random.default_rng(5)
    n = 200
    trials = pd.DataFrame({"controller": np.repeat(["smc", "pid"], n // 2),
                           "value": rng.lognormal(size=n), "tv_ratio": rng.lognormal(size=n),
                           "energy": rng.lognormal(size=n), "diverged": rng.random(n) < 0.1})
    fr = bm.fronts(trials)
    for (law, axis), col in [((law, a), c) for law in ("smc", "pid")
                             for a, c in bm.FRONT_AXES]:
        g = trials[(trials.controller == law) & (trials.diverged == 0)]
        pts = g[[col, "value"]].to_numpy()
        # brute force: no other point is at least as good on both and better on one
        keep = [p for p in pts if not any((q[0] <= p[0]) & (q[1] <= p[1]) & (
            (q[0] < p[0]) | (q[1] < p[1])) for q in pts)]
        got = fr[(fr.controller == law) & (fr.axis == axis)][["x", "y"]].to_numpy()
        np.testing.assert_array_equal(got, np.array(sorted(map(tuple, keep))))
        assert np.all(np.diff(got[:, 0]) > 0) and np.all(np.diff(got[:, 1]) < 0)


def test_benchmark_on_dask_equals_the_local_run(tmp_path: Path) -> None:
    from distributed import Client, LocalCluster

    kw = {**KW, "controllers": ["smc"], "budget": bm.Budget(trials=2, mc=2, seeds=1,
                                                           holdout=2), "robustness": False,
          "plots": False}
    kw.pop("workers")
    local = bm.benchmark(SC, out=tmp_path / "a", workers=1, **kw)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        dask = bm.benchmark(SC, out=tmp_path / "b", client=client, **kw)
    pd.testing.assert_frame_equal(local.league, dask.league)
    assert (tmp_path / "a" / "gains.toml").read_text() == (tmp_path / "b" /
                                                          "gains.toml").read_text()


def test_benchmark_on_an_external_cluster_equals_the_local_run(dask_cluster: Any,
                                                               tmp_path: Path) -> None:
    # a shipped scenario: the workers import it (SC lives in a test file)
    kw = {**KW, "controllers": ["smc"], "budget": bm.Budget(trials=2, mc=2, seeds=1,
                                                           holdout=2), "robustness": False,
          "plots": False, "duration": 0.3}
    kw.pop("workers")
    local = bm.benchmark("physical/disturbance", out=tmp_path / "a", workers=1, **kw)
    dask = bm.benchmark("physical/disturbance", out=tmp_path / "b",
                        scheduler=dask_cluster.address, **kw)
    pd.testing.assert_frame_equal(local.league, dask.league, check_exact=True)
    assert (tmp_path / "a" / "gains.toml").read_text() == (tmp_path / "b" /
                                                          "gains.toml").read_text()


def test_bad_benchmark_arguments_raise(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="holdout: must be an integer >= 2"):
        bm.Budget(holdout=1)
    with pytest.raises(ValueError, match="reference: 'ctc' is not among"):
        bm.benchmark(SC, out=tmp_path, reference="ctc", **KW)
    with pytest.raises(ValueError, match="controllers: names repeat"):
        bm.benchmark(SC, out=tmp_path, **{**KW, "controllers": ["smc", "smc"]})
    with pytest.raises(ValueError, match="robustness: the run of 0.30005 s"):
        bm.benchmark(SmallScenario(duration=0.30005), out=tmp_path, **KW)


def test_cli_benchmark_prints_the_budget_and_writes_the_league(tmp_path: Path) -> None:
    from cyltrack.cli import app

    res = CliRunner().invoke(app, ["benchmark", "physical/disturbance", "--controllers",
                                   "smc,stsmc", "--trials", "1", "--mc", "2", "--seeds", "1",
                                   "--holdout", "2", "--duration", "0.3", "--no-robustness",
                                   "--workers", "1", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "budget: 1 studies × 1 trials × 2 tuning plants per law" in res.output
    league = pd.read_csv(tmp_path / "league.csv")
    assert set(league.controller) == {"smc", "stsmc"}
    assert math.isfinite(league.heldout_mean.min())
    bad = CliRunner().invoke(app, ["benchmark", "physical/disturbance", "--holdout", "1",
                                   "--out", str(tmp_path)])
    assert bad.exit_code == 2 and "holdout: must be an integer >= 2" in bad.output
