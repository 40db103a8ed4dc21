"""Issue 15: resource bounds checked before any work, writable outputs, one-line errors with the
documented exit codes, the API's argument errors, tune's interrupted trials; and a fuzz suite of
scenario files and API arguments (a named error or a short valid run, never a traceback)."""

from __future__ import annotations

import importlib
import math
import re
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import cyltrack as ct
from cyltrack import scenarios, validation
from cyltrack.cli import app
from cyltrack.cli.app import EXIT_CODES
from cyltrack.scenarios import ScenarioError
from cyltrack.sim.disturbance import BandLimitedNoise, Step
from cyltrack.sim.simulate import prepare
from cyltrack.sweep import tuning

runner = CliRunner()

SINE = """description = "robust test"
duration = {duration}
dt_control = {dt}
{extra}
[reference]
kind = "sinusoid"
amplitude = [0.5, 0.15, 0.15]
frequency = {frequency}
offset = [0.0, 0.375, 0.6]
{tables}
"""


def sine(duration: str = "0.05", dt: str = "0.001", extra: str = "", frequency: str = "1.0",
         tables: str = "") -> str:
    return SINE.format(duration=duration, dt=dt, extra=extra, frequency=frequency,
                       tables=tables)


NOISE = """[[disturbance]]
kind = "band-limited-noise"
joint = 1
std = 1.0
bandwidth = 10.0
n = {n}
"""

UNCERTAIN = """description = "robust test"
duration = 0.05
[reference]
kind = "uncertain"
seed = 1
n_harmonics = {h}
"""


def one_line_error(output: str) -> str:
    """The output is one error line, no traceback."""
    assert "Traceback" not in output and "╭" not in output, output
    lines = [ln for ln in output.splitlines() if ln.strip()]
    assert len(lines) == 1, output
    return lines[0]


def check(tmp_path: Path, text: str | bytes, name: str = "s.toml") -> tuple[int, str]:
    p = tmp_path / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text)
    res = runner.invoke(app, ["scenarios", "--check", str(p)])
    return res.exit_code, res.output


# -- 3. resource bounds at validation ------------------------------------------------------------

@pytest.mark.parametrize(("text", "key", "limit"), [
    (sine(duration="1e7"), "duration", "steps"),                      # 74.5 GiB on main
    (sine(duration="1.0", dt="1e-12"), "duration", "steps"),
    (sine(duration="1e300", dt="1e-300"), "duration", "steps"),        # overflow on main
    (sine(extra="substeps = 1000000000"), "substeps", "substeps"),
    (sine(extra="substeps = 1000", duration="2000.0"), "substeps", "integration"),
    (sine(tables=NOISE.format(n=2000000000)), "disturbance[0].n", "noise_components"),
    (UNCERTAIN.format(h=2000000000), "reference.n_harmonics", "harmonics"),
    (sine(duration="1000.0", tables=NOISE.format(n=5000)), "disturbance[0]", "terms"),
])
def test_check_refuses_a_file_over_a_limit_naming_key_and_limit(
        tmp_path: Path, text: str, key: str, limit: str) -> None:
    code, out = check(tmp_path, text)
    assert code == 2
    line = one_line_error(out)
    assert f"s.toml: {key}: " in line
    assert f"LIMITS['{limit}']" in line
    assert f"{validation.LIMITS[limit].value:.6g}" in line


def test_limits_are_one_table_with_a_reason_each() -> None:
    for name, lim in validation.LIMITS.items():
        assert lim.value > 0 and lim.unit and len(lim.reason) > 20, name
    # the G-code reader's and the timing's bounds are the table's
    from cyltrack.printing import gcode, timing
    assert validation.LIMITS["arc_turns"].value == gcode.MAX_TURNS
    assert validation.LIMITS["layer"].value == gcode.MAX_LAYER
    assert validation.LIMITS["steps"].value == timing.MAX_SAMPLES
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    for name in validation.LIMITS:
        assert f"`{name}`" in readme, name


def test_check_reports_a_non_utf8_file(tmp_path: Path) -> None:
    code, out = check(tmp_path, b'description = "\xff\xfe"\nduration = 1.0\n')
    assert code == 2
    assert "not UTF-8" in one_line_error(out)


def test_check_runs_the_checks_run_makes(tmp_path: Path) -> None:
    # frequency = 1e200 passed --check on main, then crashed run with exit 1
    text = sine(frequency="1e200")
    code, out = check(tmp_path, text)
    assert code == 2
    assert "s.toml: reference: qdd_d is not finite at t = 0 s" in one_line_error(out)
    res = runner.invoke(app, ["run", str(tmp_path / "s.toml"), "--controller", "smc", "--out",
                              str(tmp_path / "out")])
    assert res.exit_code == 2
    assert "reference: qdd_d is not finite" in one_line_error(res.output)
    assert not (tmp_path / "out").exists()
    code, out = check(tmp_path, sine())
    assert (code, out.strip()) == (0, f"{tmp_path / 's.toml'}: ok")


def test_api_limits_before_allocating() -> None:
    arm = ct.CylindricalArm()
    ref = ct.reference.Sinusoid(amplitude=0.1, frequency=1.0, offset=(0.0, 0.375, 0.6))
    smc = ct.control.make("smc")
    with pytest.raises(ValueError, match=r"duration / dt_control: 1e\+10 exceeds .*'steps'"):
        prepare(arm, smc, ref, 1e7)
    with pytest.raises(ValueError, match=r"substeps: 1e\+09 exceeds .*'substeps'"):
        prepare(arm, smc, ref, 1.0, substeps=10**9)
    with pytest.raises(ValueError, match=r"n: 2e\+09 exceeds .*'noise_components'"):
        BandLimitedNoise(joint=1, std=1.0, bandwidth=5.0, n=2_000_000_000)
    with pytest.raises(ValueError, match=r"n_harmonics: 2e\+09 exceeds .*'harmonics'"):
        ct.reference.Uncertain(seed=0, n_harmonics=2_000_000_000)
    with pytest.raises(ValueError, match=r"ASMCNNGains.n_centres: 1e\+300 exceeds"):
        ct.control.make("asmc-nn", n_centres=1e300)
    with pytest.raises(ValueError, match=r"ASMCNNGains.n_centres: 20000 exceeds .*'centres'"):
        ct.control.make("asmc-nn", n_centres=20000)
    # memory: 10^4 saved trajectories of 10^4 periods is ~12 GB
    with pytest.raises(ValueError, match=r"bytes the run needs: .* exceeds .*'memory'"):
        ct.simulate_batch([arm] * 10_000, smc, ref, 10.0, save="trajectory")
    # noise over a long grid: the (samples × n) phase matrix
    noise = BandLimitedNoise(joint=1, std=1.0, bandwidth=5.0, n=10_000)
    with pytest.raises(ValueError, match=r"'(terms|memory)'"):
        prepare(arm, smc, ref, 1000.0, disturbance=noise)


@pytest.mark.parametrize(("text", "cause"), [
    ("G21\nG90\nG1 X0 Y0 Z0.2 F1200\nG2 X10 Y0 I5 J0 P100000 F1200\n", "extra turns exceeds"),
    ("G21\nG90\n;LAYER:99999999999999999999\nG1 X0 Y0 Z0.2 F1200\nG1 X10 Y0 E1\n",
     "layer number 99999999999999999999 exceeds"),
    ("G21\nG90\nG1 X0 Y0 Z0.2 F1200\nG4 S900000000\nG1 X10 Y0 E1\n", "more than the limit"),
])
def test_gcode_over_a_limit_is_bad_input(tmp_path: Path, text: str, cause: str) -> None:
    f = tmp_path / "part.gcode"
    f.write_text(text)
    res = runner.invoke(app, ["print", str(f), "-c", "smc", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert cause in one_line_error(res.output)


# -- 4. outputs and jobs ---------------------------------------------------------------------------

def _blocked(tmp_path: Path) -> Path:
    """A directory that cannot be made: its parent is a file (root ignores permissions)."""
    f = tmp_path / "a-file"
    f.write_text("")
    return f / "out"


@pytest.mark.parametrize("argv", [
    ["run", "paper/constant", "--controller", "smc", "--duration", "0.01"],
    ["reproduce", "--scenarios", "paper/constant", "--controllers", "smc", "--duration", "0.01",
     "--no-print", "--no-audit", "--samples", "0"],
    ["audit"],
    ["sweep", "physical/sinusoid", "--n", "2", "--controllers", "smc", "--duration", "0.01"],
    ["tune", "physical/sinusoid", "--controller", "smc", "--trials", "1", "--mc", "2",
     "--seeds", "1", "--holdout", "0", "--duration", "0.05"],
    ["benchmark", "physical/sinusoid", "--controllers", "smc", "--trials", "1"],
    ["print", "DEMO", "-c", "smc", "--moves", "3"],
])
def test_unwritable_out_is_bad_input_before_any_work(tmp_path: Path, argv: list[str],
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    sim = importlib.import_module("cyltrack.sim.simulate")  # the package exports the function

    def no_work(*a: Any, **k: Any) -> Any:
        raise AssertionError("a run started")

    monkeypatch.setattr(sim, "run_prepared", no_work)
    from cyltrack.cli.reproduce import DEMO_GCODE
    argv = [str(DEMO_GCODE) if a == "DEMO" else a for a in argv]
    out = _blocked(tmp_path)
    res = runner.invoke(app, [*argv, "--out", str(out)])
    assert res.exit_code == 2, res.output
    line = one_line_error(res.output)
    assert line.startswith("error: out: cannot write to") and "a-file" in line


def test_every_exit_code_is_documented_alike() -> None:
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    res = runner.invoke(app, ["--help"])
    for code in EXIT_CODES:
        assert re.search(rf"\b{code} ", readme[readme.index("Exit codes"):]), code
        assert f"{code} " in " ".join(res.output.split()), code


@pytest.mark.parametrize(("exc", "code", "text"), [
    (OSError(28, "No space left on device"), 3, "cannot write or read: OSError"),
    (RuntimeError("a fault"), 3, "internal error: RuntimeError: a fault"),
    (KeyboardInterrupt(), 130, "interrupted:"),
    (ValueError("gains: [bold]x[/bold] must be > 0"), 2, "error: gains: [bold]x[/bold] must"),
])
def test_every_exception_ends_in_one_line_and_its_code(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path, exc: BaseException, code: int,
        text: str) -> None:
    import cyltrack.cli.reproduce as rp

    def boom(*a: Any, **k: Any) -> Any:
        raise exc

    monkeypatch.setattr(rp, "simulate_all", boom)
    res = runner.invoke(app, ["run", "paper/constant", "--controller", "smc", "--duration",
                              "0.01", "--out", str(tmp_path / "o")])
    assert res.exit_code == code
    assert text in one_line_error(res.output)  # markup escaped: printed as written


def test_markup_in_a_file_name_is_printed_as_written(tmp_path: Path) -> None:
    code, out = check(tmp_path, "duration = [", name="[bold]x.toml")
    assert code == 2
    assert "[bold]x.toml: not valid TOML" in one_line_error(out)


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_tune_fails_trials_a_dead_process_left_running(tmp_path: Path) -> None:
    from test_tune import KW, SC
    storage = f"sqlite:///{tmp_path / 't.db'}"
    study, _ = tuning.tune_study(SC, "smc", trials=1, storage=storage, **KW)
    # a killed run leaves its trial RUNNING: one recorded by a process that is gone, one by a
    # version that recorded none, and one by this (live) process, which stays
    dead = study.ask()
    dead.set_user_attr(tuning.PROCESS_ATTR, {"host": socket.gethostname(), "pid": _dead_pid()})
    unrecorded = study.ask()
    live = study.ask()
    live.set_user_attr(tuning.PROCESS_ATTR, tuning._process())
    told: list[str] = []
    study2, _ = tuning.tune_study(SC, "smc", trials=1, storage=storage, notify=told.append, **KW)
    state = {t.number: t.state for t in study2.get_trials()}
    assert state[dead.number] == optuna.trial.TrialState.FAIL
    assert state[unrecorded.number] == optuna.trial.TrialState.FAIL
    assert state[live.number] == optuna.trial.TrialState.RUNNING
    assert len(told) == 1 and f"[{dead.number}, {unrecorded.number}]" in told[0]
    assert sum(s == optuna.trial.TrialState.COMPLETE for s in state.values()) == 2


def test_tune_ctrl_c_marks_the_trial_failed_and_exits_130(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = {"n": 0}
    real = tuning.Setup.evaluate

    def interrupt(self: Any, *a: Any, **k: Any) -> Any:
        calls["n"] += 1
        if calls["n"] == 2:  # the first trial (the first call scores the defaults)
            raise KeyboardInterrupt
        return real(self, *a, **k)

    monkeypatch.setattr(tuning.Setup, "evaluate", interrupt)
    argv = ["tune", "physical/sinusoid", "--controller", "smc", "--trials", "2", "--mc", "2",
            "--seeds", "1", "--holdout", "0", "--duration", "0.15", "--out", str(tmp_path)]
    res = runner.invoke(app, argv)
    assert res.exit_code == 130
    line = one_line_error(res.output)
    assert line.startswith("interrupted:") and "run the same command again to resume" in line
    study = optuna.load_study(study_name="physical/sinusoid@1:smc",
                              storage=f"sqlite:///{tmp_path / 'tune.db'}")
    assert [t.state for t in study.trials] == [optuna.trial.TrialState.FAIL]
    monkeypatch.setattr(tuning.Setup, "evaluate", real)
    res = runner.invoke(app, argv)  # resumes: two finished trials after the failed one
    assert res.exit_code == 0, res.output
    assert "study 'physical/sinusoid@1:smc': 2 trials" in res.output


# -- 6. the API's errors ---------------------------------------------------------------------------

ARM = ct.CylindricalArm()
REF = ct.reference.Sinusoid(amplitude=0.1, frequency=1.0, offset=(0.0, 0.375, 0.6))


@pytest.mark.parametrize(("kwargs", "exc", "pattern"), [
    ({"seed": 1.5}, TypeError, r"^seed: must be an integer >= 0, got 1\.5"),
    ({"seed": True}, TypeError, r"^seed: must be an integer"),
    ({"seed": -1}, ValueError, r"^seed: must be an integer >= 0, got -1"),
    ({"disturbance": 5}, TypeError, r"^disturbance: expected Step, Pulse"),
    ({"disturbance": [Step(joint=1, amplitude=1.0), "x"]}, TypeError, r"^disturbance\[1\]:"),
    ({"duration": "1.0"}, TypeError, r"^duration: expected a real number, got '1\.0'"),
    ({"duration": True}, TypeError, r"^duration: expected a real number"),
    ({"duration": math.nan}, ValueError, r"^duration: must be finite"),
    ({"dt_control": "0.001"}, TypeError, r"^dt_control: expected a real number"),
    ({"substeps": 2.0}, TypeError, r"^substeps: must be an integer"),
    ({"q0": "abc"}, TypeError, r"^q0: expected 3 real numbers"),
    ({"q0": [True, False, True]}, TypeError, r"^q0: expected 3 real numbers"),
    ({"noise": 3}, TypeError, r"^noise: expected MeasurementNoise"),
    ({"delay_steps": np.float64(1)}, TypeError, r"^delay_steps: must be an integer"),
])
def test_simulate_names_the_argument(kwargs: dict[str, Any], exc: type[Exception],
                                     pattern: str) -> None:
    args = {"duration": 0.01, **kwargs}
    duration = args.pop("duration")
    with pytest.raises(exc, match=pattern) as info:
        ct.simulate(ARM, ct.control.make("smc"), REF, duration, **args)
    assert isinstance(info.value, ValueError)  # every bad argument is still a ValueError


def test_numpy_integers_count_as_integers() -> None:
    res = ct.simulate(ARM, ct.control.make("smc"), REF, np.float64(0.01), seed=np.int64(3),
                      substeps=np.int32(2), delay_steps=np.int64(0))
    assert res.t.shape == (11,) and res.config["seed"] == 3
    batch = ct.simulate_batch([ARM] * 5, ct.control.make("smc"), REF, 0.01, chunk=np.int64(4),
                              seeds=[np.int64(k) for k in range(5)])
    assert batch.metrics is not None and batch.metrics.shape == (5, 9, 3)
    kept = ct.simulate_batch([ARM] * 2, ct.control.make("smc"), REF, 0.01, save="both")
    assert kept.result(np.int64(1)).t.shape == (11,)
    with pytest.raises(TypeError, match=r"^i: must be an integer, got 1\.5"):
        kept.result(1.5)


@pytest.mark.parametrize(("kwargs", "exc", "pattern"), [
    ({"window_start": math.nan}, ValueError, r"^window_start: must be finite"),
    ({"window_start": "0"}, TypeError, r"^window_start: expected a real number"),
    ({"chunk": 2.0}, TypeError, r"^chunk: must be an integer"),
    ({"seeds": [0, 1.5]}, TypeError, r"^seeds\[1\]: must be an integer"),
    ({"save": 3}, ValueError, r"^save: must be one of"),
])
def test_simulate_batch_names_the_argument(kwargs: dict[str, Any], exc: type[Exception],
                                           pattern: str) -> None:
    with pytest.raises(exc, match=pattern):
        ct.simulate_batch([ARM, ARM], ct.control.make("smc"), REF, 0.01, **kwargs)


def test_metrics_of_a_run_that_diverged_at_once_say_so() -> None:
    res = ct.simulate(ARM, ct.control.make("smc"), REF, 0.01, q0=(0.0, 0.375, 50.0),
                      bounds={"q": 10.0})
    assert res.diverged and res.t.shape[0] <= 1
    with pytest.raises(ValueError, match=r"^metrics: the run has [01] sample\(s\) \(it "
                                         r"diverged: rollout diverged at t = 0 s on joint 3"):
        res.metrics()
    ok = ct.simulate(ARM, ct.control.make("smc"), REF, 0.01)
    with pytest.raises(TypeError, match=r"^window: expected \(t0, t1\)"):
        ok.metrics(window="0:1")
    with pytest.raises(ValueError, match=r"^window\[1\]: must be finite"):
        ok.metrics(window=(0.0, math.nan))


@pytest.mark.parametrize(("name", "gains", "exc", "pattern"), [
    ("smc", {"lam": "1"}, TypeError, r"^SMCGains\.lam: expected 3 per-joint numbers"),
    ("smc", {"k": True}, TypeError, r"^SMCGains\.k: expected"),
    ("smc", {"k": math.inf}, ValueError, r"^SMCGains\.k: must be finite"),
    ("asmc-nn", {"n_centres": 2.5}, TypeError, r"^ASMCNNGains\.n_centres: expected a whole"),
    ("asmc-nn", {"n_centres": math.inf}, TypeError, r"^ASMCNNGains\.n_centres: expected a wh"),
    ("asmc-nn", {"seed": 2.0**60}, ValueError, r"^ASMCNNGains\.seed: .* exceeds .*'integer'"),
])
def test_gains_name_the_field(name: str, gains: dict[str, Any], exc: type[Exception],
                              pattern: str) -> None:
    with pytest.raises(exc, match=pattern):
        ct.control.make(name, **gains)
    assert ct.control.make("asmc-nn", n_centres=np.int64(7)).gains.n_centres == 7


def test_sweep_and_tune_entry_points_name_the_argument() -> None:
    from test_tune import KW, SC
    with pytest.raises(TypeError, match=r"^duration: expected a real number"):
        ct.sweep.run(SC, 2, controllers=["smc"], duration="0.1")
    with pytest.raises(TypeError, match=r"^n: must be an integer"):
        ct.sweep.run(SC, 2.0, controllers=["smc"])
    with pytest.raises(TypeError, match=r"^seed: must be an integer"):
        ct.sweep.run(SC, 2, controllers=["smc"], seed=0.5)
    with pytest.raises(TypeError, match=r"^trials: must be an integer"):
        tuning.tune_study(SC, "smc", trials=1.5, **KW)
    with pytest.raises(TypeError, match=r"^seeds: must be an integer"):
        tuning.tune_seeds(SC, "smc", seeds=np.float64(2), **KW)
    with pytest.raises(TypeError, match=r"^divergence_value: expected a real number"):
        tuning.setup(SC, "smc", divergence_value="1", **KW)
    assert len(tuning.setup(SC, "smc", **{**KW, "mc": np.int64(2)}).plants) == 2


# -- 7. fuzzing: scenario files and API arguments --------------------------------------------------

def _toml(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else
                                            "-inf" if v == -math.inf else repr(v))
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return "[" + ", ".join(_toml(x) for x in v) + "]"


NUMBER = st.one_of(
    st.sampled_from([0, 1, -1, 2, 8, 64, 1000, 10**9, 2 * 10**9, 2**63 - 1]),
    st.sampled_from([0.0, 1e-12, 1e-300, 1e-3, 0.01, 0.05, 0.5, 1.0, 2.0, 1e7, 1e200, 1e300,
                     -1.0, math.nan, math.inf, -math.inf]),
    st.floats(min_value=-10.0, max_value=10.0, allow_nan=False),
)
VALUE = st.one_of(NUMBER, st.booleans(), st.sampled_from(["", "arm", "x", "1.0", "[red]"]),
                  st.lists(NUMBER, min_size=0, max_size=4))
TOP = {"duration": VALUE, "dt_control": VALUE, "substeps": VALUE, "seed": VALUE,
       "q0": VALUE, "qd0": VALUE, "saturation": VALUE}
REFERENCES = {
    "sinusoid": {"amplitude": VALUE, "frequency": VALUE, "offset": VALUE},
    "uncertain": {"seed": VALUE, "n_harmonics": VALUE, "bandwidth": VALUE, "ramp_time": VALUE},
    "constant": {"value": VALUE},
}
NOISE_KEYS = {"joint": VALUE, "std": VALUE, "bandwidth": VALUE, "n": VALUE, "onset": VALUE,
              "end": VALUE}


@st.composite
def scenario_text(draw: st.DrawFn) -> str | bytes:
    lines = ['description = "fuzz"']
    # mostly a sound base, each key replaced by a fuzzed value at random
    base = {"duration": 0.02, "dt_control": 0.001}
    for key, strat in TOP.items():
        if draw(st.booleans()):
            lines.append(f"{key} = {_toml(draw(strat))}")
        elif key in base:
            lines.append(f"{key} = {_toml(base[key])}")
    kind = draw(st.sampled_from(sorted(REFERENCES)))
    lines += ["[reference]", f'kind = "{kind}"']
    if kind == "sinusoid":
        lines += ["amplitude = 0.1", "offset = [0.0, 0.375, 0.6]"]
    elif kind == "uncertain":
        lines += ["seed = 1"]
    picked = {k: draw(s) for k, s in REFERENCES[kind].items() if draw(st.booleans())}
    if kind == "sinusoid" and "frequency" not in picked:
        picked["frequency"] = 1.0
    if kind == "constant" and "value" not in picked:
        picked["value"] = [0.1, 0.3, 0.5]
    lines = [ln for ln in lines if ln.split(" = ")[0] not in picked or ln.startswith("kind")]
    lines += [f"{k} = {_toml(v)}" for k, v in picked.items()]
    if draw(st.booleans()):
        lines += ["[[disturbance]]", 'kind = "band-limited-noise"']
        noise = {"joint": 1, "std": 1.0, "bandwidth": 5.0}
        noise.update({k: draw(s) for k, s in NOISE_KEYS.items() if draw(st.booleans())})
        lines += [f"{k} = {_toml(v)}" for k, v in noise.items()]
    text = "\n".join(lines) + "\n"
    mangle = draw(st.sampled_from(["none", "none", "none", "bytes", "cut"]))
    if mangle == "bytes":
        return text.encode() + draw(st.binary(min_size=1, max_size=8))
    if mangle == "cut":
        return text[: draw(st.integers(0, len(text)))]
    return text


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(text=scenario_text())
def test_fuzz_scenario_files_give_a_named_error_or_a_short_run(tmp_path: Path,
                                                                text: str | bytes) -> None:
    p = tmp_path / "fuzz.toml"
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    try:
        sc = scenarios.load(p)
        sc.check(["smc"])
    except ScenarioError as exc:
        assert str(exc).startswith(f"{p}: ") and "\n" not in str(exc).strip()
        return
    n = round(sc.duration / sc.dt_control)
    assert n <= validation.LIMITS["steps"].value
    short = sc.with_duration(sc.dt_control * min(n, 20))
    res = short.simulate("smc")
    assert res.t.shape[0] >= 1 and (res.diverged or np.all(np.isfinite(res.q)))


JUNK = st.one_of(
    st.none(), st.booleans(), st.sampled_from(["", "1.0", "abc"]),
    st.sampled_from([0, 1, -1, 3, 10**9, 2**70, 0.0, -0.5, 1e-3, 0.01, 1.5, 1e300, math.nan,
                     math.inf]),
    st.sampled_from([np.int64(2), np.float64(0.01), np.bool_(True), np.array(0.01)]),
    st.lists(st.sampled_from([0.0, 0.1, 0.5, math.nan, True, "a"]), max_size=4),
    st.just(Step(joint=3, amplitude=1.0)), st.just(object()),
)
API_ARGS = ("duration", "dt_control", "substeps", "seed", "q0", "qd0", "disturbance",
            "saturation", "delay_steps", "bounds", "disturbance_scale", "noise")


@settings(max_examples=150, deadline=None)
@given(args=st.dictionaries(st.sampled_from(API_ARGS), JUNK, max_size=3))
def test_fuzz_api_arguments_give_a_named_error_or_a_short_run(args: dict[str, Any]) -> None:
    kwargs = {"duration": 0.01, **args}
    duration = kwargs.pop("duration")
    try:
        res = ct.simulate(ARM, ct.control.make("smc"), REF, duration, **kwargs)
    except (TypeError, ValueError) as exc:
        msg = str(exc)
        named = msg.split(":")[0].split("[")[0].split(" /")[0]
        assert named in {*API_ARGS, "reference", "periods × substeps", "bytes the run needs",
                         "sinusoid evaluations of the reference and disturbances"}, msg
        return
    assert res.t.shape[0] >= 1
    assert res.t[-1] <= 0.01 * 1e3 + 1e-9  # a short run, never a hang


@settings(max_examples=80, deadline=None)
@given(name=st.sampled_from(["smc", "asmc-nn", "pid", "fsmc"]), value=JUNK,
       field=st.sampled_from(["lam", "k", "kd", "n_centres", "seed", "eps", "switch", "width"]))
def test_fuzz_gains_give_an_error_naming_the_field(name: str, value: Any, field: str) -> None:
    try:
        ctrl = ct.control.make(name, **{field: value})
    except (TypeError, ValueError) as exc:
        assert re.match(rf"^(\w+Gains\.{field}:|\w+: unknown gain)", str(exc)), str(exc)
        return
    assert ctrl.gains.pack().dtype == np.float64
