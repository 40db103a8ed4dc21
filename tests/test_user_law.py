"""Your own controller everywhere: by 'module:Class', by register(), by an entry point, in
simulate, a sweep's worker processes, Dask and the CLI; and the probe's errors."""

from __future__ import annotations

import json
import re
import sys
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import cyltrack as ct
from cyltrack import control, scenarios
from cyltrack.cli import app
from cyltrack.control.probe import LawError
from cyltrack.sweep import run

LAWS = '''
from dataclasses import dataclass

import numpy as np

from cyltrack.control.abi import compile_law
from cyltrack.control.base import Controller, Gains
from cyltrack.model.dynamics import gravity2_s


@dataclass(frozen=True)
class MyGains(Gains):
    kp: tuple[float, float, float] = (100.0, 2500.0, 1600.0)
    kd: tuple[float, float, float] = (20.0, 600.0, 400.0)


G_KP, G_KD = MyGains.offsets("kp", "kd")


@compile_law
def my_law(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    g2 = gravity2_s(model)
    for lane in range(q.shape[1]):
        for j in range(3):
            tau_out[j, lane] = (gains[G_KP + j] * (q_d[j] - q[j, lane])
                                + gains[G_KD + j] * (qd_d[j] - qd[j, lane]))
        tau_out[1, lane] += g2


class MyPD(Controller):
    name = "my-pd"
    gains_type = MyGains
    law = staticmethod(my_law)
    tuned = ("kp", "kd")


def plain(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    tau_out[:] = 0.0


class NoDecorator(Controller):
    name = "no-decorator"
    gains_type = MyGains
    law = staticmethod(plain)


@compile_law
def extra_diag(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    for lane in range(q.shape[1]):
        for j in range(3):
            tau_out[j, lane] = 0.0
        diag[1, lane] = 1.0


class ExtraDiag(Controller):
    name = "extra-diag"
    gains_type = MyGains
    law = staticmethod(extra_diag)
    diag_names = ("a",)


@compile_law
def reads_state(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    for lane in range(q.shape[1]):
        for j in range(3):
            tau_out[j, lane] = state[lane, 0]


class EmptyState(Controller):
    name = "empty-state"
    gains_type = MyGains
    law = staticmethod(reads_state)


@compile_law
def two_joints(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    for lane in range(q.shape[1]):
        tau_out[0, lane] = 1.0
        tau_out[1, lane] = 1.0


class Unwritten(Controller):
    name = "unwritten"
    gains_type = MyGains
    law = staticmethod(two_joints)


@compile_law
def untyped(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag):
    tau_out[0, 0] = q.no_such_attribute


class Untyped(Controller):
    name = "untyped"
    gains_type = MyGains
    law = staticmethod(untyped)
'''

ENTRY = "[cyltrack.controllers]\nmy-ep = userlaws:MyPD\n"


@pytest.fixture(scope="module")
def laws(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("userlaws")
    (d / "userlaws.py").write_text(textwrap.dedent(LAWS))
    info = d / "userlaws-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: userlaws\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(ENTRY)
    sys.path.insert(0, str(d))
    yield d
    sys.path.remove(str(d))


SC = scenarios.get("physical/constant").with_duration(0.3)


def test_module_class_name_runs_like_the_builtin_it_copies(laws: Path) -> None:
    mine = SC.simulate("userlaws:MyPD")
    ref = SC.simulate("pd-gravity")
    np.testing.assert_array_equal(mine.q, ref.q)
    assert mine.config["controller"]["name"] == "my-pd"


def test_register_and_entry_point_names(laws: Path) -> None:
    import userlaws  # type: ignore[import-not-found]

    control.register(userlaws.MyPD)
    assert "my-pd" in control.names() and "my-ep" in control.names()
    assert control.resolve("my-pd") is userlaws.MyPD
    assert control.resolve("my-ep") is userlaws.MyPD
    assert control.qualified("my-pd") == "userlaws:MyPD"
    with pytest.raises(ValueError, match="taken"):
        control.register(userlaws.MyPD, name="smc")
    with pytest.raises(ValueError, match="cannot import"):
        control.make("userlaws:Missing")
    with pytest.raises(ValueError, match="unknown name"):
        control.make("no-such-law")


def test_sweep_workers_and_dask_resolve_it(laws: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import userlaws

    control.register(userlaws.MyPD)
    monkeypatch.setenv("PYTHONPATH", str(laws))  # the spawn workers import it from there
    local = run(SC, 4, controllers=["my-pd"], chunk=2)
    two = run(SC, 4, controllers=["my-pd"], chunk=2, workers=2)
    ep = run(SC, 4, controllers=["my-ep"], chunk=2, workers=2)
    cols = ["rollout", "joint", "rmse", "peak_tau"]
    np.testing.assert_array_equal(local[cols].to_numpy(), two[cols].to_numpy())
    np.testing.assert_array_equal(local[cols].to_numpy(), ep[cols].to_numpy())
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cl, Client(cl) as client:
        dk = run(SC, 4, controllers=["userlaws:MyPD"], chunk=2, client=client)
    np.testing.assert_array_equal(local[cols].to_numpy(), dk[cols].to_numpy())


def test_the_cli_takes_it(laws: Path, tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["run", "physical/constant", "--controller", "userlaws:MyPD",
                                   "--duration", "0.2", "--out", str(tmp_path), "--no-audit"])
    assert res.exit_code == 0, res.output


def test_tune_searches_the_space_a_law_declares(laws: Path, tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    import userlaws

    from cyltrack.sweep import tuning

    # log-uniform over [g0/10, 10 g0] around each default, per joint (tuning's docstring)
    space = tuning.search_space("userlaws:MyPD")
    want = {f"{f}_{j + 1}": (g / 10.0, g * 10.0) for f in ("kp", "kd")
            for j, g in enumerate(getattr(userlaws.MyGains(), f))}
    assert space == want

    class Undeclared(userlaws.MyPD):
        tuned = ()

    class Misspelt(userlaws.MyPD):
        tuned = ("kq",)

    control.register(Undeclared, name="undeclared-pd")
    control.register(Misspelt, name="misspelt-pd")
    with pytest.raises(ValueError, match=r"no search space for 'undeclared-pd': declare"):
        tuning.search_space("undeclared-pd")
    with pytest.raises(ValueError, match=r"\['kq'\] are not fields of MyGains"):
        tuning.search_space("misspelt-pd")
    monkeypatch.setenv("PYTHONPATH", str(laws))
    for name in ("userlaws:MyPD", "my-ep"):
        res = CliRunner().invoke(app, ["tune", "physical/constant", "-c", name, "--trials", "2",
                                       "--mc", "2", "--seeds", "1", "--holdout", "0",
                                       "--duration", "0.6", "--out", str(tmp_path / name)])
        assert res.exit_code == 0, res.output
        text = res.output
        assert f"[gains.{json.dumps(name)}]" in text and "kp = [" in text and "kd = [" in text
        head, *rest = text[text.index("[gains."):].splitlines()
        body = [ln for ln in rest[:2] if re.match(r"^k[pd] = \[", ln)]
        table = tomllib.loads("\n".join([head, *body]))
        assert set(table["gains"][name]) == {"kp", "kd"}


@pytest.mark.parametrize(("cls", "match"), [
    ("NoDecorator", "compile_law"),
    ("ExtraDiag", r"diag has len\(diag_names\) = 1 rows"),
    ("EmptyState", "initial_state's length 0"),
    ("Unwritten", "tau_out is not finite"),
    ("Untyped", "does not compile to the law signature"),
])
def test_the_probe_says_what_to_fix(laws: Path, cls: str, match: str) -> None:
    with pytest.raises(LawError, match=match):
        ct.simulate(ct.CylindricalArm(), control.make(f"userlaws:{cls}"),
                    ct.reference.Constant((0.1, 0.4, 0.6)), 0.01)
