"""The ``cyltrack`` command through typer's CliRunner: every subcommand, ``--help``, and the exit
codes 0 (ok), 1 (a run diverged, outputs still written), 2 (bad input, nothing runs)."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from cyltrack import scenarios
from cyltrack.cli import app

runner = CliRunner()

ISSUE_COLUMNS = ["scenario", "controller", "joint", "rmse", "mae", "max_abs_error", "iae", "ise",
                 "itae", "settling_time", "overshoot", "rise_time", "steady_state_error",
                 "control_energy", "rms_tau", "peak_tau", "chattering", "saturation_fraction",
                 "limit_depth", "limit_fraction", "diverged"]


@pytest.mark.parametrize("sub", ["reproduce", "run", "scenarios", "audit"])
def test_help(sub: str) -> None:
    res = runner.invoke(app, [sub, "--help"])
    assert res.exit_code == 0, res.output
    assert "Usage" in res.output
    if sub in ("reproduce", "run"):
        assert "Exit codes" in res.output and "--out" in res.output


def test_app_help_documents_exit_codes() -> None:
    res = runner.invoke(app, ["--help"])
    assert res.exit_code == 0
    for cmd in ("reproduce", "run", "scenarios", "audit"):
        assert cmd in res.output
    assert "Exit codes" in res.output


def test_scenarios_lists_ids_one_per_line() -> None:
    res = runner.invoke(app, ["scenarios"])
    assert res.exit_code == 0
    assert res.output.splitlines() == list(scenarios.SCENARIOS)


def test_scenarios_schema_is_json() -> None:
    res = runner.invoke(app, ["scenarios", "--schema"])
    assert res.exit_code == 0
    schema = json.loads(res.output)
    assert schema["title"] == "cyltrack scenario file"
    assert "reference" in schema["properties"]


GOOD = """description = "cli test"
duration = 0.1
[reference]
kind = "constant"
value = [0.2, 0.3, 0.4]
"""


def test_scenarios_check(tmp_path: Path) -> None:
    good = tmp_path / "good.toml"
    good.write_text(GOOD)
    bad = tmp_path / "bad.toml"
    bad.write_text(GOOD.replace("duration = 0.1", "duration = 0.1\nspeed = 2"))
    assert runner.invoke(app, ["scenarios", "--check", str(good)]).exit_code == 0
    res = runner.invoke(app, ["scenarios", "--check", str(bad)])
    assert res.exit_code == 2
    assert "bad.toml: speed: unknown key" in " ".join(res.output.split())


def test_run_writes_every_file(tmp_path: Path) -> None:
    out = tmp_path / "o"
    res = runner.invoke(app, ["run", "paper/constant", "--controller", "smc", "--controller",
                              "asmc-nn", "--duration", "0.2", "--out", str(out), "--no-audit",
                              "--figures"])
    assert res.exit_code == 0, res.output
    df = pd.read_csv(out / "metrics.csv")
    assert list(df.columns) == ISSUE_COLUMNS
    assert len(df) == 2 * 3
    assert set(df.controller) == {"smc", "asmc-nn"} and set(df.joint) == {1, 2, 3}
    assert not df.diverged.any()
    for name in ("metrics.md", "margins.csv", "claims.md", "report.html"):
        assert (out / name).stat().st_size > 0
    figs = {p.name for p in (out / "figures").iterdir()}
    assert figs == {"paper_constant-v1_response.png", "paper_constant-v1_error.png",
                    "paper_constant-v1_torque.png", "paper_constant-v1_network_asmc-nn.png"}
    assert not (out / "audit").exists()


def test_run_writes_pngs_only_when_asked_and_the_report_always(tmp_path: Path) -> None:
    out = tmp_path / "o"
    res = runner.invoke(app, ["run", "paper/constant", "-c", "smc", "--duration", "0.2",
                              "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert not (out / "figures").exists() and "figures/" not in res.output
    page = (out / "report.html").read_text()
    # the scenario's three figures, their traces as base64 float32 typed arrays
    for kind in ("response", "error", "torque"):
        assert f'id="fig-paper_constant-v1_{kind}"' in page, kind
    assert '"dtype":"f4"' in page


def test_run_accepts_a_toml_path(tmp_path: Path) -> None:
    f = tmp_path / "mine@3.toml"
    f.write_text(GOOD)
    out = tmp_path / "o"
    res = runner.invoke(app, ["run", str(f), "--controller", "pid", "--out", str(out),
                              "--no-audit"])
    assert res.exit_code == 0, res.output
    assert set(pd.read_csv(out / "metrics.csv").scenario) == {"mine@3"}


@pytest.mark.parametrize(("args", "phrase"), [
    (["run", "paper/nope"], "unknown id 'paper/nope'"),
    (["run", "paper/constant", "--controller", "magic"], "unknown name 'magic'"),
    (["reproduce", "--scenarios", "physical/none"], "unknown id 'physical/none'"),
    (["reproduce", "--controllers", "magic"], "unknown name 'magic'"),
    (["run", "paper/constant", "--duration", "0.0105"], "whole multiple"),
])
def test_bad_input_exits_2_and_writes_nothing(tmp_path: Path, args: list[str],
                                              phrase: str) -> None:
    out = tmp_path / "o"
    res = runner.invoke(app, [*args, "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert phrase in " ".join(res.output.split())
    assert not out.exists()


def test_a_broken_file_exits_2_naming_file_and_key(tmp_path: Path) -> None:
    f = tmp_path / "broken.toml"
    f.write_text(GOOD + "[[disturbance]]\nkind = 'step'\njoint = 5\namplitude = 1.0\n")
    out = tmp_path / "o"
    res = runner.invoke(app, ["run", str(f), "--out", str(out)])
    assert res.exit_code == 2
    text = " ".join(res.output.split())
    assert "broken.toml: disturbance[0].joint: input should be less than or equal to 3" in text
    assert not out.exists()


def test_usage_errors_exit_2() -> None:
    assert runner.invoke(app, ["run"]).exit_code == 2               # missing argument
    assert runner.invoke(app, ["reproduce", "--bogus"]).exit_code == 2


def test_a_diverging_run_exits_1_and_still_writes(tmp_path: Path) -> None:
    """A set-point beyond a tight divergence bound: q3 crosses |q| = 0.5 on its way to 0.8."""
    f = tmp_path / "diverge.toml"
    f.write_text(GOOD.replace("[0.2, 0.3, 0.4]", "[0.0, 0.0, 0.8]").replace(
        "duration = 0.1", "duration = 1.0\nq0 = [0.0, 0.0, 0.0]\nwithin_limits = false")
        + "[bounds]\nq = 0.5\n")
    out = tmp_path / "o"
    res = runner.invoke(app, ["run", str(f), "--controller", "smc", "--out", str(out),
                              "--no-audit"])
    assert res.exit_code == 1, res.output
    assert "diverged" in res.output
    df = pd.read_csv(out / "metrics.csv")
    assert df.diverged.all()
    assert (out / "report.html").exists()


def test_reproduce_subset_with_audit(tmp_path: Path) -> None:
    out = tmp_path / "o"
    res = runner.invoke(app, ["reproduce", "--scenarios", "paper/constant", "--scenarios",
                              "paper/disturbance", "--controllers", "asmc-nn", "--controllers",
                              "smc", "--duration", "0.6", "--out", str(out)])
    assert res.exit_code == 0, res.output
    df = pd.read_csv(out / "metrics.csv")
    assert len(df) == 2 * 2 * 3
    claims = (out / "claims.md").read_text()
    assert "paper/constant@1: ASMC-NN settles within 0.5 s, no overshoot, on q2" in claims
    assert "paper/disturbance@1: ASMC-NN lower error under the joint-3 disturbance than SMC " \
           "on q3" in claims
    # judged on 30 paired samples (the default), one row per claim and joint, with the
    # defaults and with the tuned gains shipped for both scenarios
    cc = pd.read_csv(out / "claims.csv")
    assert list(cc.columns) == ["claim", "gains", "scenario", "controller_a", "controller_b",
                                "metric", "window", "n", "estimate_a", "estimate_b", "ratio",
                                "ci_low", "ci_high", "verdict"]
    assert len(cc) == 2 * (3 + 3) and (cc.n == 30).all()
    assert (cc.gains.value_counts() == 6).all() and set(cc.gains) == {"defaults", "tuned"}
    assert "## With the defaults" in claims and "## With the tuned gains" in claims
    # the tuned rows ran the shipped gains: another result than the defaults on the same draws
    by = cc.set_index(["gains", "claim"]).ratio
    assert any(by["tuned"][c] != by["defaults"][c] for c in by["defaults"].index)
    assert set(cc.verdict) <= {"holds", "does not hold", "no significant difference",
                               "below resolution"}
    rmse = cc[cc.metric == "rmse"]
    assert (rmse.ci_low <= rmse.ratio).all() and (rmse.ratio <= rmse.ci_high).all()
    assert "## Divergences" in claims
    assert (out / "metrics_whole.csv").exists()
    # the robustness conditions: smc's and asmc-nn's per joint on both scenarios, and the
    # 200 N step on joint 3 against K = 50 is a condition that cannot hold for smc
    mg = pd.read_csv(out / "margins.csv")
    assert set(mg.scenario) == {"paper/constant@1", "paper/disturbance@1"}
    assert len(mg) == 2 * 2 * 3
    step = mg[(mg.scenario == "paper/disturbance@1") & (mg.controller == "smc") & (mg.joint == 3)]
    assert not step.holds.iloc[0] and step.required.iloc[0] >= 200.0
    assert "## Robustness conditions" in claims and "| paper/disturbance@1 | smc | 3 |" in claims
    assert 'id="margins-scenario-2"' in (out / "report.html").read_text()
    audit = pd.read_csv(out / "audit" / "audit.csv")
    assert any("smc-paper" in d for d in audit.defect)
    for name in ("audit.md", "audit_printed_model.png", "audit_printed_laws.png"):
        assert (out / "audit" / name).exists()
    # the demo print: the shipped part tracked by the same controllers, in print/ and the page
    contour = pd.read_csv(out / "print" / "contour_metrics.csv")
    assert set(contour.controller) == {"asmc-nn", "smc"}
    overall = contour[contour.layer == "all"].set_index("controller")
    assert (overall.rmse_extruding > 0).all() and (overall.max_extruding < 1e-3).all()
    page = (out / "report.html").read_text()
    assert 'id="print-table"' in page
    for name in ("print_xy_contour.png", "print_path_3d.png", "print_contour_time.png",
                 "print_layer0.gif"):
        assert (out / "print" / "figures" / name).exists()
        assert f'data-name="{name}"' in page
    section = page.split('<section id="print">')[1].split("</section>")[0]
    assert section.count('src="data:image/png;base64,') == 3
    assert section.count('src="data:image/gif;base64,') == 1


def test_reproduce_without_the_print_and_with_a_missing_gcode(tmp_path: Path) -> None:
    base = ["reproduce", "--scenarios", "paper/constant", "--controllers", "smc", "--duration",
            "0.1", "--no-audit"]
    res = runner.invoke(app, [*base, "--no-print", "--out", str(tmp_path / "n")])
    assert res.exit_code == 0, res.output
    assert not (tmp_path / "n" / "print").exists()
    assert 'id="print-table"' not in (tmp_path / "n" / "report.html").read_text()
    res = runner.invoke(app, [*base, "--gcode", str(tmp_path / "none.gcode"), "--out",
                              str(tmp_path / "m")])
    assert res.exit_code == 2
    assert "gcode: no such file" in res.output
    assert not (tmp_path / "m").exists()


def test_audit_alone(tmp_path: Path) -> None:
    out = tmp_path / "a"
    res = runner.invoke(app, ["audit", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert (out / "audit.csv").exists() and (out / "audit_printed_model.png").exists()


def test_version() -> None:
    import cyltrack

    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0 and res.output.strip() == f"cyltrack {cyltrack.__version__}"


def test_one_default_output_folder_for_the_commands_and_the_api() -> None:
    """The Python functions that write files default to the folder the commands write into."""
    import inspect

    from cyltrack.cli.app import OUT
    from cyltrack.sweep import benchmark, tuning

    assert OUT == "cyltrack-out"
    for fn, want in ((tuning.tune_study, OUT), (tuning.tune_seeds, OUT),
                     (benchmark.benchmark, f"{OUT}/benchmark")):
        assert inspect.signature(fn).parameters["out"].default == want, fn.__name__
