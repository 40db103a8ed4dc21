"""Constrained gain tuning: the windowed SI objective against an independent computation, the
constraints, the defaults' flag, held-out plants, resumable SQLite studies, the CLI."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import pytest
from typer.testing import CliRunner

import cyltrack as ct
from cyltrack.model.kinematics import forward_kinematics
from cyltrack.sweep import tune, tuning
from cyltrack.sweep.spec import parse
from test_sweep import SmallScenario

SC = SmallScenario(duration=0.5, metrics_window=(0.2, 0.4))
KW: dict[str, Any] = {"mc": 3, "vary": "mass=0.2,payload=0:1", "seed": 4}


def test_search_space_is_log_uniform_around_the_defaults() -> None:
    space = tuning.search_space("smc")
    assert space["lam_1"] == pytest.approx((10.0 / 5, 10.0 * 5))
    assert space["kd_2"] == pytest.approx((1000.0 / 10, 1000.0 * 10))
    assert set(space) == {f"{g}_{j}" for g in ("lam", "k", "kd") for j in (1, 2, 3)}
    assert tuning.search_space("smc", {"k": 0.0}).keys().isdisjoint({"k_1", "k_2", "k_3"})
    with pytest.raises(ValueError, match="controller: unknown name 'nope'"):
        tuning.search_space("nope")
    g = tuning.gains_from_params("smc", {"lam_2": 3.0, "kd_1": 7.0})
    assert g["lam"] == (10.0, 3.0, 10.0) and g["kd"] == (7.0, 1000.0, 700.0)


def test_default_constraints_are_the_plants_actuator_and_bernsteins_bound() -> None:
    plant = ct.CylindricalArm(ct.ArmParameters(tau_max=(50.0, 800.0, 200.0)))
    lim = tuning.Constraints().resolve(plant)
    assert lim.tau_max == (50.0, 800.0, 200.0)
    # |τ̇| ≤ 2π f_b τ_max for a torque bounded by τ_max and band-limited to f_b = 50 Hz
    assert lim.tv_max == pytest.approx(tuple(2 * math.pi * 50.0 * x for x in lim.tau_max))
    assert lim.q_min == plant.params.q_min and lim.q_max == plant.params.q_max
    lim2 = tuning.Constraints(tau_max=10.0, tv_max=(1.0, 2.0, 3.0), bandwidth=5.0).resolve(plant)
    assert lim2.tau_max == (10.0, 10.0, 10.0) and lim2.tv_max == (1.0, 2.0, 3.0)
    assert tuning.Constraints(tau_max=10.0, bandwidth=5.0).resolve(plant).tv_max == \
        pytest.approx((2 * math.pi * 5.0 * 10.0,) * 3)
    with pytest.raises(ValueError, match="tau_max: joint 2 must be a number > 0"):
        tuning.Constraints(tau_max=(1.0, -1.0, 1.0))
    with pytest.raises(ValueError, match="tv_max: expected one number or one per joint"):
        tuning.Constraints(tv_max=(1.0, 2.0))
    with pytest.raises(ValueError, match="bandwidth: must be a finite number > 0 Hz"):
        tuning.Constraints(bandwidth=0.0)


def test_evaluation_matches_an_independent_computation_of_each_rollout() -> None:
    spec = parse(KW["vary"])
    items = tuning.draws(SC, spec, 4, 2)
    ev = tuning.evaluate(SC, "smc", {}, items, spec=spec, duration=0.5, window=(0.2, 0.4))
    ev_j = tuning.evaluate(SC, "smc", {}, items, spec=spec, duration=0.5, window=(0.2, 0.4),
                           objective="rmse")
    for i, d in enumerate(items):
        res = ct.simulate(d.plant, ct.control.make("smc"), SC.reference, 0.5, nominal=SC.model,
                          disturbance=SC.disturbance, disturbance_scale=[d.dist_scale] * 3,
                          seed=d.sim_seed)
        inside = (res.t >= 0.2 - 1e-9) & (res.t <= 0.4 + 1e-9)
        e_tip = np.linalg.norm(forward_kinematics(res.q) - forward_kinematics(res.q_d), axis=1)
        assert ev.tip[i] == pytest.approx(math.sqrt(np.mean(e_tip[inside] ** 2)), rel=1e-12)
        assert ev.value[i] == ev.tip[i]
        e = res.q_d - res.q
        rmse = np.sqrt(np.mean(e[inside] ** 2, axis=0))
        np.testing.assert_allclose(ev.error[i], rmse, rtol=1e-12)
        assert ev_j.value[i] == pytest.approx(rmse.sum(), rel=1e-12)
        # the torque quantities over the whole run, not the window
        np.testing.assert_allclose(ev.peak[i], np.abs(res.tau_cmd).max(axis=0), rtol=0)
        tv = np.abs(np.diff(res.tau, axis=0)).sum(axis=0) / 0.5
        np.testing.assert_allclose(ev.chattering[i], tv, rtol=1e-12)
        assert np.all(ev.excess[i] == 0.0)  # the sinusoid stays inside the joint limits
    assert not ev.diverged.any()
    assert ev.score() == pytest.approx(ev.tip.mean(), rel=1e-15)
    lim = tuning.Constraints().resolve(SC.plant)
    cons = ev.constraint_values(lim)
    assert cons[0] == pytest.approx(ev.peak[:, 0].max() / 100.0 - 1.0)
    assert cons[6] == 0.0
    back = tuning.Evaluation.from_frame(ev.to_frame(), "tip_rmse", 0.5)
    np.testing.assert_array_equal(back.peak, ev.peak)
    np.testing.assert_array_equal(back.tip, ev.tip)


def test_the_peak_bound_from_a_start_reads_the_command_from_that_time_on() -> None:
    spec = parse(KW["vary"])
    items = tuning.draws(SC, spec, 4, 2)
    t0 = 0.1
    ev = tuning.evaluate(SC, "smc", {}, items, spec=spec, duration=0.5, window=(0.2, 0.4),
                         peak_from=t0)
    for i, d in enumerate(items):
        res = ct.simulate(d.plant, ct.control.make("smc"), SC.reference, 0.5, nominal=SC.model,
                          disturbance=SC.disturbance, disturbance_scale=[d.dist_scale] * 3,
                          seed=d.sim_seed)
        after = res.t >= t0 - 1e-12
        np.testing.assert_array_equal(ev.peak[i], np.abs(res.tau_cmd[after]).max(axis=0))
        # the start's command is the larger: the arm starts at rest on the moving reference
        assert np.abs(res.tau_cmd).max() > ev.peak[i].max()
    # the bound of a scenario's [tuning] table, and the option over it
    sc = ct.scenarios.get("physical/sinusoid@1")
    assert tuning.Constraints().resolve(sc.plant, sc).peak_from == 0.1
    assert tuning.Constraints(peak_from=0.0).resolve(sc.plant, sc).peak_from == 0.0
    paper = ct.scenarios.get("paper/sinusoid@1")
    lim = tuning.Constraints().resolve(paper.plant, paper)
    assert lim.tau_max == (math.inf,) * 3 and lim.tv_max == (math.inf,) * 3
    assert not lim.joint_limits and lim.peak_from == 0.0
    with pytest.raises(ValueError, match="peak_from: must be a finite number of seconds >= 0"):
        tuning.Constraints(peak_from=-0.1)
    with pytest.raises(ValueError, match="peak_from: the peak bound must start within the run"):
        tuning.setup(SC, "smc", constraints=tuning.Constraints(peak_from=0.5), **KW)


def _ev(peak: float, diverged: bool = False) -> tuning.Evaluation:
    z = np.zeros((2, 3))
    return tuning.Evaluation("tip_rmse", np.ones(2), np.ones(2), z, np.full((2, 3), peak), z, z,
                             z, np.array([diverged, False]), 1.0)


def test_kept_returns_only_a_set_that_meets_every_bound_on_the_held_out_plants() -> None:
    lim = tuning.Limits(tau_max=(10.0,) * 3, tv_max=(math.inf,) * 3, q_min=(-9.0,) * 3,
                        q_max=(9.0,) * 3)

    def result(k: int, value: float, feasible: bool) -> tuning.StudyResult:
        return tuning.StudyResult("smc", f"s:r{k}", k, 5, 0, value, feasible, (0.0,) * 8, {},
                                  {}, 1.0, True, (0.0,) * 8)

    res = [result(0, 0.2, True), result(1, 0.1, True), result(2, 0.05, False)]
    # r1 is best on the tuning plants but breaks the peak bound on a held-out plant: r0 is kept
    held = {"r0": _ev(9.0), "r1": _ev(11.0), "r2": _ev(1.0), "defaults": _ev(1.0)}
    assert tuning.kept(res, held, lim) == "r0"
    # r2 was infeasible on the tuning plants: never kept, however it does held out
    assert tuning.kept(res, {**held, "r0": _ev(12.0)}, lim) == "defaults"
    assert tuning.kept(res, {**held, "r0": _ev(9.0, diverged=True), "defaults": _ev(10.5)},
                       lim) is None


def test_a_diverged_rollout_breaks_the_divergence_constraint() -> None:
    # joint 3 under kd·s with a zero-order hold is unstable once kd·dt/m3 > 2 (test_sweep)
    spec = parse("mass=0.2")
    items = tuning.draws(SC, spec, 0, 2)
    # the explicit step (the implicit default takes K_D at s_{k+1} and stays stable)
    ev = tuning.evaluate(SC, "smc", {"kd": (500.0, 1000.0, 60000.0), "switch": "ratio",
                                     "discretisation": "explicit"}, items, spec=spec,
                         duration=0.5, window=(0.2, 0.4))
    assert ev.diverged.all() and np.isnan(ev.value).all()
    lim = tuning.Constraints().resolve(SC.plant)
    assert ev.constraint_values(lim)[6] == 2.0 and not ev.feasible(lim)
    assert ev.score(divergence_value=1.0) == 1.0
    assert not ev.rollout_feasible(lim).any()


def test_holdout_plants_are_drawn_apart_from_the_tuning_plants() -> None:
    spec = parse("mass=0.2,inertia=0.2,payload=0:2")
    tune_p = tuning.draws(SC, spec, 0, 32)
    held = tuning.draws(SC, spec, tuning.holdout_seed(0), 32)
    assert tuning.holdout_seed(0) != tuning.holdout_seed(1)
    assert tuning.holdout_seed(0) >= 2 ** 64  # no seed a person types
    for name in ("m1", "m2", "m3", "I3", "payload"):
        a = {getattr(d.plant.params, name) for d in tune_p}
        b = {getattr(d.plant.params, name) for d in held}
        assert len(a) == len(b) == 32 and a.isdisjoint(b)
    assert {d.sim_seed for d in tune_p}.isdisjoint({d.sim_seed for d in held})
    # and the held-out stream is the same whatever the tuning plants' count
    assert [d.plant.params.m3 for d in tuning.draws(SC, spec, tuning.holdout_seed(0), 3)] == \
        [d.plant.params.m3 for d in held[:3]]


def test_tuning_never_returns_a_set_that_breaks_a_constraint_excluding_the_defaults(
        tmp_path: Path) -> None:
    spec = parse(KW["vary"])
    s = tuning.setup(SC, "smc", **KW)
    d_peak = s.evaluate(s.base).peak.max(axis=0)
    # a joint-3 bound 20 % under the defaults' peak: the defaults are infeasible
    cons = tuning.Constraints(tau_max=(math.inf, math.inf, 0.8 * d_peak[2]), tv_max=math.inf)
    study, base = tuning.tune_study(SC, "smc", trials=6, constraints=cons,
                                    storage=f"sqlite:///{tmp_path / 't.db'}", **KW)
    r = tuning.study_result(study, "smc", base)
    assert not r.defaults_feasible and r.defaults_constraints[2] > 0
    feasible = [t for t in study.trials if t.user_attrs["feasible"]]
    if r.feasible:
        fresh = tuning.evaluate(SC, "smc", r.gains, tuning.draws(SC, spec, 4, 3), spec=spec,
                                duration=0.5, window=(0.2, 0.4))
        assert fresh.peak[:, 2].max() <= 0.8 * d_peak[2]
        assert r.value == min(t.value for t in feasible)
    else:
        assert not feasible
    # a bound nothing can meet: the result says so and is the least infeasible trial
    tiny = tuning.Constraints(tau_max=1e-6)
    study2, base2 = tuning.tune_study(SC, "smc", trials=3, constraints=tiny,
                                      storage=f"sqlite:///{tmp_path / 'u.db'}", **KW)
    r2 = tuning.study_result(study2, "smc", base2)
    assert not r2.feasible and not r2.defaults_better
    viol = [sum(max(0.0, c) for c in t.user_attrs["constraints"]) for t in study2.trials]
    assert sum(max(0.0, c) for c in r2.constraints) == min(viol)


def test_the_defaults_better_flag_on_a_space_far_below_the_defaults(tmp_path: Path) -> None:
    # every gain 500-1000× below its default: the loop barely acts (the arm sinks out of its
    # joint limits, so they are not checked here), the defaults must win
    far = {k: (lo / 100.0, lo / 50.0) for k, (lo, _) in tuning.search_space("smc").items()}
    cons = tuning.Constraints(tau_max=math.inf, tv_max=math.inf, joint_limits=False)
    study, base = tuning.tune_study(SC, "smc", trials=3, constraints=cons, space=far,
                                    storage=f"sqlite:///{tmp_path / 't.db'}", **KW)
    r = tuning.study_result(study, "smc", base)
    assert r.defaults_feasible and r.feasible
    assert r.defaults_value < r.value and r.defaults_better
    # the flag's definition, on hand-made results
    kw = {f.name: getattr(r, f.name) for f in tuning.StudyResult.__dataclass_fields__.values()}
    assert not tuning.StudyResult(**{**kw, "defaults_value": r.value * 2}).defaults_better
    assert not tuning.StudyResult(**{**kw, "defaults_feasible": False}).defaults_better
    assert tuning.StudyResult(**{**kw, "feasible": False,
                                 "defaults_value": r.value * 2}).defaults_better
    with pytest.raises(ValueError, match="space: 'gamma_1' is not a tuned parameter"):
        tuning.tune_study(SC, "smc", trials=1, space={"gamma_1": (1.0, 2.0)}, **KW)


def test_a_resumed_study_equals_an_uninterrupted_one(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    cons = tuning.Constraints()
    # 12 trials: past TPE's 10 random start-up trials
    whole = tune(SC, "smc", trials=12, constraints=cons,
                 storage=f"sqlite:///{tmp_path / 'a.db'}", **KW)
    cols = [c for c in whole.columns if c.startswith("params_")]
    storage = f"sqlite:///{tmp_path / 'b.db'}"
    tune(SC, "smc", trials=1, constraints=cons, storage=storage, **KW)
    # the next trial is interrupted inside its rollouts: it is left FAIL, and ignored
    real, calls = tuning.evaluate, []

    def interrupted(*args: Any, **kwargs: Any) -> Any:
        calls.append(1)
        raise KeyboardInterrupt

    monkeypatch.setattr(tuning, "evaluate", interrupted)
    with pytest.raises(KeyboardInterrupt):
        tune(SC, "smc", trials=1, constraints=cons, storage=storage, **KW)
    assert calls
    monkeypatch.setattr(tuning, "evaluate", real)
    resumed = tune(SC, "smc", trials=12, constraints=cons, storage=storage, until=True, **KW)
    assert list(resumed.state) == ["COMPLETE", "FAIL"] + ["COMPLETE"] * 11
    done = resumed[resumed.state == "COMPLETE"]
    np.testing.assert_array_equal(done[cols].to_numpy(), whole[cols].to_numpy())
    np.testing.assert_array_equal(done.value.to_numpy(), whole.value.to_numpy())
    # the trials really differ from each other, and a resumed sampler does not replay them
    assert len({tuple(r) for r in whole[cols].to_numpy()}) == 12
    study = optuna.load_study(study_name="test/step@1:smc", storage=storage)
    assert len(study.trials) == 13
    with pytest.raises(ValueError, match="storage: study .* other settings \\(objective"):
        tune(SC, "smc", trials=1, storage=storage, objective="ise", constraints=cons, **KW)


def test_bad_tune_arguments_raise() -> None:
    with pytest.raises(ValueError, match="objective: must be one of"):
        tune(SC, "smc", trials=1, objective="fast", **KW)
    with pytest.raises(ValueError, match="trials: must be an integer >= 0"):
        tune(SC, "smc", trials=-1, **KW)
    with pytest.raises(ValueError, match="divergence_value: must be a finite number >= 0"):
        tune(SC, "smc", trials=1, divergence_value=-1.0, **KW)
    with pytest.raises(ValueError, match="constraints: expected tuning.Constraints"):
        tune(SC, "smc", trials=1, constraints={"tau_max": 1.0}, **KW)
    with pytest.raises(ValueError, match="seeds: must be an integer >= 1"):
        tuning.tune_seeds(SC, "smc", seeds=0, **KW)


def test_toml_snippet_loads_back_to_the_very_gains() -> None:
    g = {"lam": (10.0 / 3, 2.0 ** 0.5, 7.1234567890123456), "k": (1e-9, 3.0, 5.0), "x": 0.1}
    table = tomllib.loads(tuning.toml_snippet("asmc-nn", g, "two\nlines"))["gains"]["asmc-nn"]
    assert tuple(table["lam"]) == g["lam"] and tuple(table["k"]) == g["k"] and table["x"] == 0.1


def test_cli_tune_judges_on_held_out_plants_and_prints_a_toml_table(tmp_path: Path) -> None:
    from cyltrack.cli import app

    res = CliRunner().invoke(app, ["tune", "physical/disturbance", "--controller", "smc",
                                   "--trials", "2", "--mc", "2", "--seeds", "2", "--holdout",
                                   "3", "--duration", "0.3", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "held-out (3 plants)" in res.output and "defaults on the same tuning plants" in \
        res.output
    assert res.output.count("study 'physical/disturbance@1:smc") == 2
    snippet = res.output[res.output.index("# cyltrack tune"):]
    table = tomllib.loads(snippet)["gains"]["smc"]
    assert set(table) == {"lam", "k", "kd"} and all(len(v) == 3 for v in table.values())
    assert (tmp_path / "tune.db").is_file()
    bad = CliRunner().invoke(app, ["tune", "physical/disturbance", "--controller", "nope",
                                   "--out", str(tmp_path)])
    assert bad.exit_code == 2 and "nope" in bad.output
    bad = CliRunner().invoke(app, ["tune", "physical/disturbance", "--controller", "smc",
                                   "--tau-max", "1,2", "--out", str(tmp_path)])
    assert bad.exit_code == 2 and "tau-max: expected one number or one per joint" in bad.output


def test_a_point_the_law_rejects_is_an_infeasible_trial_not_a_crash(tmp_path: Path) -> None:
    # asmc-gain's k0 must lie in [k_min, k_max] = [0, 100] on joint 1: a box wholly beyond it
    # makes every trial a point the gains reject, which the study records and goes past
    space = {"k0_1": (150.0, 200.0)}
    study, base = tuning.tune_study(SC, "asmc-gain", trials=2, space=space,
                                    storage=f"sqlite:///{tmp_path / 't.db'}", **KW)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(done) == 2
    for t in done:
        assert t.params["k0_1"] >= 150.0
        assert t.user_attrs["feasible"] is False
        assert "k0: joint 1 must lie in [k_min, k_max]" in t.user_attrs["invalid"]
        assert all(c > 0 for c in t.user_attrs["constraints"])
    r = tuning.study_result(study, "asmc-gain", base)
    assert not r.feasible
