"""The commands' one spelling for controllers (``--controllers a,b``, repeatable, with
``--controller`` and ``-c`` as aliases), their one default output folder, and tables that fit an
80-column terminal."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from cyltrack.cli import app
from cyltrack.cli.app import OUT, console

runner = CliRunner()


@pytest.fixture
def narrow(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(console, "size", (80, 40))


def _fits(output: str) -> None:
    wide = [line for line in output.splitlines() if len(line) > 80]
    assert not wide, "\n".join(wide)


def test_every_spelling_of_the_controllers_chooses_the_same(tmp_path: Path,
                                                            narrow: None) -> None:
    frames = []
    for i, args in enumerate((["--controllers", "smc,pid"], ["--controller", "smc",
                              "--controller", "pid"], ["-c", "smc", "--controllers", "pid"])):
        out = tmp_path / str(i)
        res = runner.invoke(app, ["run", "paper/constant", *args, "--duration", "0.2",
                                  "--out", str(out)])
        assert res.exit_code == 0, res.output
        _fits(res.output)
        # the caption explains the blank cells (a set-point that has not settled by 0.2 s)
        assert "never stays within 2 %" in " ".join(res.output.split())
        frames.append(pd.read_csv(out / "metrics.csv"))
    for f in frames[1:]:
        pd.testing.assert_frame_equal(f, frames[0])
    assert list(dict.fromkeys(frames[0].controller)) == ["smc", "pid"]


def test_sweep_and_benchmark_tables_fit_80_columns(tmp_path: Path, narrow: None) -> None:
    res = runner.invoke(app, ["sweep", "physical/disturbance", "--n", "3", "-c", "smc",
                              "-c", "asmc-nn", "--duration", "0.2", "--no-plots",
                              "--out", str(tmp_path / "s")])
    assert res.exit_code == 0, res.output
    _fits(res.output)
    assert set(pd.read_csv(tmp_path / "s" / "summary.csv").controller) == {"smc", "asmc-nn"}
    res = runner.invoke(app, ["benchmark", "physical/disturbance", "--controllers",
                              "smc,stsmc", "--trials", "1", "--mc", "2", "--seeds", "1",
                              "--holdout", "2", "--duration", "0.2", "--no-robustness",
                              "--no-plots", "--workers", "1", "--out", str(tmp_path / "b")])
    assert res.exit_code == 0, res.output
    _fits(res.output)
    assert "constraints and robustness" in res.output


def test_tune_takes_one_controller_by_any_spelling(tmp_path: Path) -> None:
    res = runner.invoke(app, ["tune", "physical/disturbance", "-c", "smc,pid", "--out",
                              str(tmp_path)])
    assert res.exit_code == 2
    assert "tune takes one controller, got 2: smc, pid" in " ".join(res.output.split())


def test_every_command_writes_under_one_default_folder() -> None:
    for sub in ("reproduce", "run", "audit", "print", "sweep", "tune", "benchmark"):
        res = runner.invoke(app, [sub, "--help"], env={"COLUMNS": "200"})
        assert res.exit_code == 0, res.output
        text = " ".join(res.output.split())
        assert OUT in text, sub
        assert "default out/" not in text and "[default: out]" not in text, sub
