"""The warm-up process of ``cyltrack reproduce`` (cyltrack.sim.warmup): skipped when the cache is
warm, its claims, its failures never the run's, nothing left running, the same outputs."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from cyltrack import control
from cyltrack.cli import app
from cyltrack.cli.reproduce import warmup_items
from cyltrack.sim import warmup

runner = CliRunner()


def _helper(code: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def test_no_process_when_the_cache_is_warm(monkeypatch: pytest.MonkeyPatch) -> None:
    control.resolve("pid").law  # noqa: B018 - compiled, or loaded, so its index is on disk
    assert warmup.cached("law:pid")
    started: list[Any] = []
    monkeypatch.setattr(subprocess, "Popen", lambda *a, **k: started.append(a))
    assert warmup.start(["law:pid"]) is None
    assert started == []


def test_unknown_items_are_never_cached_and_the_off_switch(
        monkeypatch: pytest.MonkeyPatch) -> None:
    assert not warmup.cached("law:no-such-law")
    assert not warmup.cached("nothing")
    monkeypatch.setenv("CYLTRACK_WARMUP", "off")
    assert warmup.start(["law:no-such-law"]) is None


def test_a_helper_that_cannot_start_is_no_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sys, "executable", "/nonexistent/python")
    assert warmup.start(["law:no-such-law"]) is None
    assert warmup._active is None


def test_the_helper_skips_what_the_run_claimed_and_compiles_groups_together(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    done: list[str] = []
    monkeypatch.setattr(warmup, "compile_item", done.append)
    tmp_path = tmp_path / "claims"
    tmp_path.mkdir()
    run = warmup.Warmup(_helper("pass"), str(tmp_path))
    run.wait("law:smc")  # the run claims smc: the helper must not compile it
    assert run.owned == {"law_smc"}
    warmup.run_items(str(tmp_path), ["law:asmc-nn", "law:smc", "batch", "law:asmc-nn-paper"])
    # ASMC-NN and its printed form share a group: compiled one after the other, by one process
    assert done == ["law:asmc-nn", "law:asmc-nn-paper", "batch"]
    assert sorted(p.name for p in tmp_path.glob("*.done")) == ["batch.done", "law_asmc-nn.done"]
    # the run, reaching an item the helper is done with, returns at once
    run.wait("law:asmc-nn-paper")
    assert run.owned == {"law_smc"}
    run.stop()


def test_a_failing_item_is_marked_done(tmp_path: Path) -> None:
    warmup.run_items(str(tmp_path), ["law:no-such-law"])
    assert (tmp_path / "law_no-such-law.done").exists()


def test_the_run_stops_waiting_for_a_helper_that_died(tmp_path: Path) -> None:
    tmp_path = tmp_path / "claims"
    tmp_path.mkdir()
    (tmp_path / "batch.claim").touch()  # held by a helper that exits without finishing it
    run = warmup.Warmup(_helper("import sys; sys.exit(3)"), str(tmp_path))
    run.wait("batch")
    assert run.proc.poll() == 3
    run.stop()


def test_stop_ends_a_running_helper(tmp_path: Path) -> None:
    d = tmp_path / "claims"
    d.mkdir()
    run = warmup.Warmup(_helper("import time; time.sleep(60)"), str(d))
    run.stop()
    assert run.proc.poll() is not None
    assert not d.exists()


def test_reproduce_items() -> None:
    assert warmup_items(["asmc-nn", "smc", "pid"], audit=True, samples=30) == [
        "batch", "law:pid", "law:smc", "law:asmc-nn", "law:smc-paper", "law:asmc-nn-paper"]
    assert warmup_items(["smc"], audit=False, samples=0) == ["law:smc"]


def test_reproduce_with_a_live_helper_writes_the_same_outputs(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    args = ["reproduce", "--scenarios", "paper/constant", "--controllers", "smc",
            "--controllers", "pid", "--duration", "0.3", "--samples", "2", "--no-print",
            "--no-audit", "--no-figures"]
    monkeypatch.setenv("CYLTRACK_WARMUP", "off")
    res = runner.invoke(app, [*args, "--out", str(tmp_path / "off")])
    assert res.exit_code == 0, res.output
    monkeypatch.delenv("CYLTRACK_WARMUP")
    # every item taken as uncached, so a helper runs beside the run, loading what it claims
    monkeypatch.setattr(warmup, "cached", lambda item: False)
    started: list[warmup.Warmup] = []
    real_start = warmup.start

    def spy(items: list[str]) -> warmup.Warmup | None:
        w = real_start(items)
        if w is not None:
            started.append(w)
        return w

    monkeypatch.setattr(warmup, "start", spy)
    res_on = runner.invoke(app, [*args, "--out", str(tmp_path / "on")])
    assert res_on.exit_code == 0, res_on.output
    assert len(started) == 1
    assert started[0].proc.poll() is not None  # nothing left running
    assert not os.path.exists(started[0].directory)
    assert warmup._active is None
    # the helper prints nothing: the same lines, but for the folder and the elapsed times
    def plain(text: str, folder: str) -> str:
        return re.sub(r"\d+:\d\d:\d\d", "T", text.replace(str(tmp_path / folder), "OUT"))

    assert plain(res_on.output, "on") == plain(res.output, "off")
    for name in ("metrics.csv", "metrics_whole.csv", "margins.csv", "claims.csv"):
        assert (tmp_path / "on" / name).read_bytes() == (tmp_path / "off" / name).read_bytes()
