"""Scenario files: every shipped file validates, builds what it says and runs; broken files each
give one message naming the file, the dotted key and the constraint, and nothing runs."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from cyltrack import reference, scenarios
from cyltrack.model import ArmParameters, CylindricalArm
from cyltrack.scenarios import ScenarioError
from cyltrack.sim import MeasurementNoise, Step

DATA = Path(scenarios.__file__).parents[1] / "data" / "scenarios"

EXPECTED_IDS = {
    "paper/constant@1", "paper/uncertain@1", "paper/sinusoid@1", "paper/disturbance@1",
    "physical/constant@1", "physical/sinusoid@1", "physical/mismatch@1", "physical/payload@1",
    "physical/friction@1", "physical/noise@1", "physical/disturbance@1", "physical/mismatch@2",
}

PHYS_SIN = reference.Sinusoid(amplitude=(math.pi / 6, 0.15, 0.15), frequency=1.0,
                              offset=(0.0, 0.375, 0.6))


def test_shipped_ids_and_paper_order() -> None:
    assert set(scenarios.SCENARIOS) == EXPECTED_IDS
    assert scenarios.PAPER == ("paper/constant@1", "paper/uncertain@1", "paper/sinusoid@1",
                               "paper/disturbance@1")
    files = {p.relative_to(DATA).as_posix().removesuffix(".toml") for p in DATA.rglob("*.toml")}
    assert files == EXPECTED_IDS


def test_get_with_and_without_version() -> None:
    assert scenarios.get("paper/constant") is scenarios.get("paper/constant@1")
    with pytest.raises(ScenarioError, match="unknown id 'paper/nope'"):
        scenarios.get("paper/nope")
    with pytest.raises(ValueError, match="unknown id"):
        scenarios.get("paper/constant@9")


def test_paper_scenarios_are_the_printed_ones() -> None:
    """Independent of the files: the values written here from the paper and *Choices*, §1."""
    nominal = CylindricalArm()
    c = scenarios.get("paper/constant@1")
    assert c.reference == reference.Constant((math.pi / 3, math.pi / 2, math.pi))
    assert (c.duration, c.q0, c.qd0, c.dt_control) == (2.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                                       1e-3)
    s = scenarios.get("paper/sinusoid@1")
    assert s.reference == reference.Sinusoid(amplitude=1.0, frequency=1.0)
    d = scenarios.get("paper/disturbance@1")
    assert d.reference == s.reference
    assert d.disturbance == (Step(3, 200.0, onset=0.5),)
    u = scenarios.get("paper/uncertain@1")
    assert u.reference == reference.Uncertain(seed=2025, bandwidth=1.0, amplitude=(1, 1, 1),
                                              offset=(0, 0, 0))
    for sc in (c, s, d, u):
        assert sc.plant == nominal and sc.model == nominal
        assert sc.saturation is None and sc.noise is None   # as printed: no limits


def test_physical_and_uncertainty_variants() -> None:
    p0 = ArmParameters()
    nominal = CylindricalArm()
    m = scenarios.get("physical/mismatch@1")
    assert m.reference == PHYS_SIN and m.model == nominal
    assert m.plant.params.m1 == p0.m1 * 1.3 and m.plant.params.I3 == p0.I3 * 1.3
    assert m.plant.params.payload == 0.0
    assert m.plant.params.viscous == (5.0, 40.0, 40.0)
    assert m.metrics_window == (10.0, 20.0) and m.duration == 20.0
    pay = scenarios.get("physical/payload@1")
    assert pay.plant == CylindricalArm(payload=2.0) and pay.model == nominal
    fr = scenarios.get("physical/friction@1")
    assert fr.plant.params.m3 == p0.m3 and fr.plant.params.coulomb == (2.0, 20.0, 20.0)
    assert fr.model == nominal
    nz = scenarios.get("physical/noise@1")
    assert nz.noise == MeasurementNoise((1e-4,) * 3, (0.01,) * 3) and nz.plant == nz.model
    dist = scenarios.get("physical/disturbance@1")
    assert dist.disturbance == (Step(3, 30.0, onset=0.5),)
    const = scenarios.get("physical/constant@1")
    assert const.q0 == (0.0, 0.1, 0.35)
    lo, hi = np.array(p0.q_min), np.array(p0.q_max)
    for sid in EXPECTED_IDS:
        if sid.startswith("physical/"):
            sc = scenarios.get(sid)
            qd, _, _ = sc.reference.sample(np.linspace(0, sc.duration, 501))
            assert np.all(qd >= lo) and np.all(qd <= hi), sid   # within the joint limits
            if sid != "physical/mismatch@1":
                assert sc.saturation == "arm", sid


@pytest.mark.parametrize("sid", sorted(EXPECTED_IDS))
def test_every_shipped_scenario_runs_briefly(sid: str) -> None:
    sc = scenarios.get(sid).with_duration(0.05)
    res = sc.simulate("smc")
    assert not res.diverged
    assert res.t[-1] == pytest.approx(0.05)
    m = sc.metrics(res)
    assert np.all(np.isfinite(m["rmse"]))


def test_every_file_comments_its_choices() -> None:
    for p in DATA.rglob("*.toml"):
        text = p.read_text()
        assert text.count("#") >= 2, p   # the open choices are stated
        tomllib.loads(text)


def test_every_scenario_states_and_justifies_its_score_window() -> None:
    # a window after the transient, or (paper/constant: the claim is about the transient) the
    # whole run said so in the file; each with a comment right above the table
    for sid in scenarios.SCENARIOS:
        sc = scenarios.get(sid)
        text = (DATA / f"{sid}.toml").read_text()
        if sc.metrics_window is None:
            assert "Scored over the whole run" in text, sid
            continue
        assert sc.metrics_window[0] > 0.0, sid
        above = text.split("[metrics]")[0].rstrip().splitlines()[-1]
        assert above.startswith("# "), sid   # the justification, just above the table
    # every physical scenario starts its peak bound after the catch-up, and says why above it
    for sid in [s for s in scenarios.SCENARIOS if s.startswith("physical/")]:
        sc = scenarios.get(sid)
        if sid == "physical/mismatch@1":
            continue   # predates the [tuning] table: its bound starts at 0 (pass --peak-from)
        assert 0.0 < sc.tuning_peak_from < sc.metrics_window[0], sid
        assert "[tuning]" in (DATA / f"{sid}.toml").read_text(), sid
    for sid in scenarios.PAPER:
        sc = scenarios.get(sid)
        assert not sc.tuning_actuator_limits and not sc.tuning_joint_limits, sid


def test_run_kwargs_reach_simulate() -> None:
    sc = scenarios.get("physical/noise@1").with_duration(0.01)
    res = sc.simulate("pid")
    assert res.config["noise"] == {"q_std": [1e-4] * 3, "qd_std": [0.01] * 3}
    assert res.config["seed"] == 7
    assert res.config["saturation"] == list(ArmParameters().tau_max)


def test_with_duration_drops_a_window_that_no_longer_fits() -> None:
    sc = scenarios.get("physical/mismatch@1")
    assert sc.with_duration(15.0).metrics_window is None
    with pytest.raises(ScenarioError, match="duration: must be a whole multiple"):
        sc.with_duration(0.0105)


def test_json_schema_describes_the_format() -> None:
    schema = scenarios.json_schema()
    json.dumps(schema)
    assert schema["additionalProperties"] is False
    assert set(schema["required"]) == {"description", "reference", "duration"}
    assert "vary" in schema["properties"]


# -- broken files ---------------------------------------------------------------------------------

GOOD = """
description = "a test"
duration = 0.1
[reference]
kind = "constant"
value = [0.1, 0.2, 0.3]
"""


def _write(tmp_path: Path, text: str, name: str = "mine.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_a_good_user_file_loads(tmp_path: Path) -> None:
    sc = scenarios.load(_write(tmp_path, GOOD + "[vary.plant]\nmass_scale = [0.8, 1.2]\n"))
    assert sc.id == "mine" and sc.reference == reference.Constant((0.1, 0.2, 0.3))
    assert sc.vary == {"plant": {"mass_scale": [0.8, 1.2]}}
    assert scenarios.resolve(str(tmp_path / "mine.toml")).id == "mine"


BROKEN = [
    # (file text, dotted key, a phrase of the constraint)
    (GOOD + "colour = 'red'\n", "reference.colour", "unknown key"),
    (GOOD.replace("duration = 0.1", "duration = 0.1\nspeed = 3"), "speed", "unknown key"),
    (GOOD.replace("0.1\n", "'0.1'\n", 1), "duration", "valid number"),
    (GOOD.replace("duration = 0.1", "duration = nan"), "duration", "must be finite"),
    (GOOD.replace("duration = 0.1", "duration = -1.0"), "duration", "greater than 0"),
    (GOOD.replace("duration = 0.1", "duration = 0.1005"), "duration", "whole multiple"),
    (GOOD.replace('description = "a test"\n', ""), "description", "required key is missing"),
    (GOOD.replace("[0.1, 0.2, 0.3]", "[0.1, 0.2]"), "reference.value", "at least 3"),
    (GOOD.replace('"constant"', '"spiral"'), "reference.kind", "does not match"),
    (GOOD + "[[disturbance]]\nkind = 'step'\njoint = 4\namplitude = 1.0\n",
     "disturbance[0].joint", "less than or equal to 3"),
    (GOOD + "[[disturbance]]\nkind = 'step'\njoint = 3\namplitude = 1.0\nonset = 0.5\n"
            "end = 0.2\n", "disturbance[0].end", "must be after onset"),
    (GOOD + "[[disturbance]]\nkind = 'step'\njoint = 3.0\namplitude = 1.0\n",
     "disturbance[0].joint", "valid integer"),
    (GOOD + "[plant]\nc3 = 2.0\n", "plant.c3", "must be <= l3"),
    (GOOD + "[plant]\nm1 = -3.0\n", "plant.m1", "greater than 0"),
    (GOOD + "[model]\nviscous = [1.0, -1.0, 0.0]\n", "model.viscous[1]",
     "greater than or equal to 0"),
    (GOOD + "[noise]\nq_std = [inf, 0.0, 0.0]\n", "noise.q_std[0]", "must be finite"),
    (GOOD + "[metrics]\nwindow = [0.05, 0.5]\n", "metrics.window", "<= duration"),
    (GOOD + "[tuning]\npeak_from = 0.1\n", "tuning.peak_from", "must be < duration"),
    (GOOD + "[tuning]\npeak_from = -0.1\n", "tuning.peak_from", "greater than or equal to 0"),
    (GOOD + "[tuning]\nactuator_limits = 1\n", "tuning.actuator_limits", "valid boolean"),
    (GOOD.replace("duration = 0.1", "duration = 0.1\nsaturation = 'yes'"), "saturation",
     "'arm'"),
    (GOOD.replace("duration = 0.1", "duration = 0.1\ncontrollers = ['smc', 'magic']"),
     "controllers[1]", "unknown controller 'magic'"),
    (GOOD + "[gains.smc]\nk = -5.0\n", "gains.smc.k", "must be >= 0"),
    (GOOD + "[vary]\nx = [[1, 2]]\n", "vary.x[0]", "numbers, strings or booleans"),
    (GOOD.replace("duration = 0.1", "duration = 0.1\nvary = 3"), "vary", "valid dictionary"),
]


@pytest.mark.parametrize(("text", "key", "phrase"), BROKEN,
                         ids=[f"{i}-{k}" for i, (_, k, _) in enumerate(BROKEN)])
def test_a_broken_file_names_file_key_and_constraint(tmp_path: Path, text: str, key: str,
                                                     phrase: str, monkeypatch) -> None:
    import cyltrack.scenarios.loader as loader

    def no_run(*a: object, **k: object) -> None:
        raise AssertionError("a broken scenario must not run")

    monkeypatch.setattr(loader, "simulate", no_run)
    p = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        scenarios.load(p)
    err = info.value
    assert err.source == str(p) and err.key == key
    assert phrase in err.constraint
    assert str(err).startswith(f"{p}: {key}: ")
    assert "\n" not in str(err)   # one message


def test_toml_syntax_and_missing_file(tmp_path: Path) -> None:
    p = _write(tmp_path, "description = \n")
    with pytest.raises(ScenarioError, match=r"mine\.toml: not valid TOML"):
        scenarios.load(p)
    with pytest.raises(ScenarioError, match="cannot read the file"):
        scenarios.load(tmp_path / "absent.toml")


def _summary_metric_by_metric(res, window, band, atol):
    """summary's definition, written out as one public metric function per key (what summary
    evaluated before it became one pass over the signals)."""
    from cyltrack import metrics as m

    t, e, tau, q, qd = res.t, res.e, res.tau, res.q, res.q_d
    mask = m.window_mask(t, window)
    tw, qw, qdw, ew = t[mask], q[mask], qd[mask], e[mask]
    y0, yf = q[0], qdw[-1]
    width = m._band_width(band, np.max(np.abs(qdw - y0), axis=0), yf, np.full(3, atol))
    moving = np.max(np.abs(qdw - yf), axis=0) > 1e-9 * np.maximum(1.0, np.abs(yf))
    lim = res.config["joint_limits"]
    tau_max = res.config["saturation"]
    nan = np.full(3, np.nan)
    return {
        "rmse": m.rmse(t, e, window=window), "mae": m.mae(t, e, window=window),
        "max_abs_error": m.max_abs_error(t, e, window=window),
        "iae": m.iae(t, e, window=window), "ise": m.ise(t, e, window=window),
        "itae": m.itae(t, e, window=window),
        "settling_time": m._settle_from_deviation(tw, ew, width),
        "overshoot": np.where(moving, np.nan, m.overshoot(tw, qw, yf, y0)),
        "rise_time": np.where(moving, np.nan, m.rise_time(tw, qw, yf, y0)),
        "steady_state_error": m.steady_state_error(t, e, window=window),
        "control_energy": m.control_energy(t, tau, window=window),
        "rms_tau": m.rms_tau(t, tau, window=window), "peak_tau": m.peak_tau(t, tau, window=window),
        "chattering": m.chattering(t, tau, window=window),
        "saturation_fraction": (nan if tau_max is None
                                else m.saturation_fraction(t, tau, tau_max, window=window)),
        "limit_depth": m.limit_depth(t, q, lim["q_min"], lim["q_max"], window=window),
        "limit_fraction": m.limit_fraction(t, q, lim["q_min"], lim["q_max"], window=window),
    }


@pytest.mark.parametrize("sid", ["physical/mismatch", "paper/disturbance"])
def test_one_pass_summary_equals_the_metrics_one_by_one(sid: str) -> None:
    """The score window's and the whole run's metrics of a real run, bit for bit those of the
    public per-metric functions (NaN where they are NaN)."""
    sc = scenarios.resolve(sid)
    res = sc.simulate("asmc-nn")
    assert sc.score_window(res) is not None
    for window in (sc.score_window(res), None, (0.25, 0.75)):
        got = res.metrics(window=window, band=sc.metrics_band, atol=sc.metrics_atol)
        want = _summary_metric_by_metric(res, window, sc.metrics_band, sc.metrics_atol)
        assert list(got) == list(want)
        for k in want:
            np.testing.assert_array_equal(got[k], want[k], err_msg=f"{sid} {window} {k}")
            assert got[k].dtype == np.float64 and got[k].shape == (3,)


def test_check_hands_its_prepared_runs_to_simulate() -> None:
    """Scenario.check returns each controller's prepared run; simulating from it gives the
    rollout simulate prepares itself, bit for bit."""
    from cyltrack.sim.simulate import Prepared

    sc = scenarios.resolve("physical/mismatch").with_duration(0.3)
    names = ["smc", "asmc-nn"]
    prepared = sc.check(names)
    assert list(prepared) == names and all(isinstance(p, Prepared) for p in prepared.values())
    for name in names:
        a, b = sc.simulate(name, prepared[name]), sc.simulate(name)
        for field_name in ("t", "q", "qd", "tau", "tau_cmd", "q_d", "d"):
            np.testing.assert_array_equal(getattr(a, field_name), getattr(b, field_name))
        assert a.diag.keys() == b.diag.keys()
        for k in a.diag:
            np.testing.assert_array_equal(a.diag[k], b.diag[k])
        assert a.config == b.config and a.divergence == b.divergence
    with pytest.raises(TypeError, match="prepared: expected a Prepared run"):
        sc.simulate("smc", {"t": 0})  # type: ignore[arg-type]


def test_score_window_is_the_whole_run_when_the_run_ends_first() -> None:
    sc = scenarios.resolve("paper/disturbance")
    assert sc.metrics_window is not None
    lo, hi = sc.metrics_window
    res = sc.with_duration(hi).simulate("pid")
    assert sc.score_window(res) == (lo, hi)
    short = sc.with_duration(lo + 0.1)  # with_duration drops the window; the scenario keeps it
    assert sc.score_window(short.simulate("pid")) is None
