"""Monte Carlo sweeps (issue 6): the --vary grammar, seeds, executors, divergence, resume, CLI.

Most tests use a small scenario defined here (1 s of the physical sinusoid, a 30 N step on joint 3
at 0.5 s, no limits) so they do not depend on the scenario files; the CLI tests use a shipped id.
"""

from __future__ import annotations

import math
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import cyltrack as ct
from cyltrack.reference import Sinusoid
from cyltrack.sim.batch import BATCH_METRICS, result_metrics
from cyltrack.sim.disturbance import Step
from cyltrack.sweep import montecarlo as mcm
from cyltrack.sweep import parse, run, summarize
from cyltrack.sweep.executors import check_scheduler_address
from cyltrack.sweep.spec import VarySpec


@dataclass(frozen=True)
class SmallScenario:
    id: str = "test/step@1"
    reference: Any = Sinusoid(amplitude=(math.pi / 6, 0.15, 0.15), frequency=1.0,
                              offset=(0.0, 0.375, 0.6))
    duration: float = 1.0
    plant: ct.CylindricalArm = field(default_factory=ct.CylindricalArm)
    model: ct.CylindricalArm = field(default_factory=ct.CylindricalArm)
    disturbance: Any = (Step(3, 30.0, onset=0.5),)
    metrics_window: Any = None
    vary: Any = None

    def run_kwargs(self) -> dict[str, Any]:
        return {"q0": None, "nominal": self.model, "disturbance": self.disturbance}


SC = SmallScenario()
VARY = "mass=0.3,inertia=0.3,payload=0:2,viscous=0:20,coulomb=0:5,dist=0.5:1.5,noise_q=1e-4"


# -- the spec grammar --------------------------------------------------------------------------
def test_spec_parses_numbers_and_ranges() -> None:
    s = parse(" mass = 0.3, payload=0:2 ,dist=0.5:1.5,noise_qd=0.01,onset=0.25")
    assert s == VarySpec(mass=0.3, payload=(0.0, 2.0), dist=(0.5, 1.5), noise_qd=0.01,
                         onset=(0.25, 0.25))
    assert parse(s.to_string()) == s
    assert parse(s.as_dict()) == s  # the TOML form reads back
    assert parse({"payload": [0, 2], "viscous": "1:3"}) == VarySpec(payload=(0.0, 2.0),
                                                                    viscous=(1.0, 3.0))
    assert parse(None) == VarySpec() == parse("")


@pytest.mark.parametrize(("spec", "needle"), [
    ("mass=1.2", "mass: must be 0 <= r < 1"),
    ("mass=0.1:0.2", "mass: takes one number"),
    ("payload=2:1", "payload: range LO:HI needs LO <= HI"),
    ("viscous=-1:5", "viscous: must be >= 0"),
    ("weight=3", "unknown key 'weight'"),
    ("mass=0.1,mass=0.2", "key 'mass' given twice"),
    ("mass", "each item is KEY=VALUE"),
    ("dist=a:b", "dist: expected a number, got 'a'"),
    ("dist=1:2:3", "dist: a range is LO:HI"),
    ("noise_q=0:1", "noise_q: takes one number"),
    ("mass=0.1,,dist=1", "empty item"),
    ("mass=nan", "mass: must be finite"),
])
def test_bad_specs_name_key_and_constraint(spec: str, needle: str) -> None:
    with pytest.raises(ValueError, match="^vary: ") as err:
        parse(spec)
    assert needle in str(err.value)


def test_scenario_vary_is_overridden_key_by_key() -> None:
    sc = SmallScenario(vary={"mass": 0.1, "payload": [0, 1]})
    assert mcm.resolve_spec(sc, "payload=1:2") == VarySpec(mass=0.1, payload=(1.0, 2.0))
    assert mcm.resolve_spec(SC, None) == parse(mcm.DEFAULT_VARY)
    with pytest.raises(ValueError, match="onset: scenario 'test/none@1' has no disturbance"):
        mcm.resolve_spec(SmallScenario(id="test/none@1", disturbance=None), "onset=0.1:0.2")


# -- seeds and draws ---------------------------------------------------------------------------
def test_rollout_seed_is_the_spawned_child() -> None:
    children = np.random.SeedSequence(7).spawn(5)
    for i, c in enumerate(children):
        rng, sim = mcm.rollout_seeds(7, i)
        d, s = c.spawn(2)
        assert rng.random() == np.random.default_rng(d).random()
        assert sim == int(s.generate_state(1, np.uint64)[0])


def test_draws_respect_their_ranges() -> None:
    spec = parse("mass=0.3,inertia=0.5,payload=1:2,viscous=0:20,dist=0.5:1.5,onset=0.2:0.4")
    p0 = SC.plant.params
    for i in range(200):
        d = mcm.draw(spec, SC.plant, 3, i)
        p = d.plant.params
        for name in ("m1", "m2", "m3"):
            assert abs(getattr(p, name) / getattr(p0, name) - 1) <= 0.3
        assert abs(p.I3 / p0.I3 - 1) <= 0.5
        assert 1 <= p.payload <= 2 and 0.5 <= d.dist_scale <= 1.5
        assert all(0 <= b <= 20 for b in p.viscous) and p.coulomb == p0.coulomb
        assert d.onset is not None and 0.2 <= d.onset <= 0.4
        assert abs(d.onset / 1e-3 - round(d.onset / 1e-3)) < 1e-6  # on the control grid
    # a key's draw does not depend on which other keys are set
    a = mcm.draw(parse("payload=0:2"), SC.plant, 3, 11).plant.params.payload
    b = mcm.draw(parse("payload=0:2,mass=0.2,dist=0:1"), SC.plant, 3, 11).plant.params.payload
    assert a == b


def test_a_sweep_rollout_is_the_single_rollout_with_its_draws() -> None:
    vary = VARY + ",onset=0.3:0.6"
    df = run(SC, 6, controllers=["smc"], vary=vary, seed=5, chunk=4)
    spec = parse(vary)
    for i in (1, 4):
        d = mcm.draw(spec, SC.plant, 5, i)
        dist = (Step(3, 30.0, onset=d.onset),)
        res = ct.simulate(d.plant, ct.control.make("smc"), SC.reference, 1.0, nominal=SC.model,
                          disturbance=dist, disturbance_scale=[d.dist_scale] * 3,
                          noise=ct.sim.MeasurementNoise(q_std=(1e-4,) * 3), seed=d.sim_seed)
        ref = result_metrics(res)
        rows = df[df.rollout == i].sort_values("joint")
        got = rows[list(BATCH_METRICS)].to_numpy().T
        np.testing.assert_array_equal(got, ref)
        assert rows.m3.iloc[0] == d.plant.params.m3 and rows.onset.iloc[0] == d.onset


# -- executors ---------------------------------------------------------------------------------
def test_identical_metrics_across_executors() -> None:
    from distributed import Client, LocalCluster

    kw = {"controllers": ["smc", "asmc-nn"], "vary": VARY, "seed": 11}
    one = run(SC, 24, chunk=24, **kw)
    two = run(SC, 24, chunk=6, workers=2, **kw)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        dask = run(SC, 24, chunk=5, client=client, **kw)
    assert one.shape == (2 * 24 * 3, len(one.columns))
    assert one[list(BATCH_METRICS)].notna().all().all()
    pd.testing.assert_frame_equal(one, two, check_exact=True)
    pd.testing.assert_frame_equal(one, dask, check_exact=True)
    # and the rollouts really differ from each other
    assert one[one.joint == 3].rmse.nunique() == 2 * 24


# -- an external cluster: `dask scheduler` and `dask worker` processes -----------------------
#: a shipped scenario (workers import it; the small one above lives in this test file)
EXT = {"controllers": ["smc", "asmc-nn"], "vary": "mass=0.3,inertia=0.3,dist=0.5:1.5",
       "seed": 4, "duration": 0.5}


def test_an_external_cluster_gives_the_local_results(dask_cluster: Any,
                                                     tmp_path: Path) -> None:
    local = run("physical/disturbance", 12, chunk=12, **EXT)
    seen: list[tuple[int, int]] = []
    dask = run("physical/disturbance", 12, chunk=4, scheduler=dask_cluster.address,
               out=tmp_path / "o", progress=lambda d, t: seen.append((d, t)), **EXT)
    pd.testing.assert_frame_equal(local, dask, check_exact=True)
    # the progress over chunks: 0, then one call per chunk of 4 rollouts (2 laws × 3 chunks)
    assert seen == [(4 * k, 24) for k in range(7)]
    assert len(list((tmp_path / "o" / "chunks").glob("*/*.json"))) == 6


def test_the_cli_reaches_the_cluster_through_the_environment(dask_cluster: Any,
                                                              tmp_path: Path) -> None:
    from cyltrack.cli import app

    res = CliRunner().invoke(app, ["sweep", "physical/disturbance", "--n", "6", "--controllers",
                                   "smc", "--duration", "0.5", "--chunk", "3", "--out",
                                   str(tmp_path), "--no-plots"],
                             env={"DASK_SCHEDULER_ADDRESS": dask_cluster.address})
    assert res.exit_code == 0, res.output
    assert "6/6" in res.output  # the bar, over the chunks' rollouts
    local = run("physical/disturbance", 6, controllers=["smc"], duration=0.5)
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "rollouts.parquet"), local,
                                  check_exact=True)


def test_a_law_the_workers_cannot_import_is_named_before_work(
        dask_cluster: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "only_here.py").write_text("from cyltrack.control import REGISTRY\n"
                                           "PD = REGISTRY['pd-gravity']\n")
    monkeypatch.syspath_prepend(str(tmp_path))  # this process sees it, the workers do not
    with pytest.raises(ValueError, match="controllers: 'only_here:PD' does not resolve on "
                                         "worker tcp://127.0.0.1:[0-9]+ .*cannot import"):
        run("physical/disturbance", 4, controllers=["only_here:PD"], duration=0.5,
            scheduler=dask_cluster.address, out=tmp_path / "o")
    assert not list((tmp_path / "o").glob("chunks/*/*"))


def test_a_worker_with_another_cyltrack_is_refused(tmp_path: Path) -> None:
    from distributed import Client

    from cyltrack.sweep import executors as ex
    from dask_cluster import SRC, external_cluster

    # the same version, one comment more: another source key (another build of the package)
    other = tmp_path / "src"
    shutil.copytree(Path(SRC) / "cyltrack", other / "cyltrack",
                    ignore=shutil.ignore_patterns("__pycache__"))
    with open(other / "cyltrack" / "metrics.py", "a") as f:
        f.write("# edited on the worker\n")
    with external_cluster(tmp_path / "logs", workers=1,
                          worker_pythonpath=str(other)) as cl:
        with pytest.raises(ValueError, match=r"scheduler: worker tcp://\S+ has cyltrack "
                                             r"\S+ \(source key [0-9a-f]{16}\), this process "
                                             r".*install the same cyltrack on every worker"):
            run("physical/disturbance", 2, controllers=["smc"], scheduler=cl.address)
        # a worker that joins after the check is refused by the task itself
        with Client(cl.address, timeout="30s", set_as_default=False) as client:
            fut = client.submit(ex.on_worker, len, [1], ex.identity(), pure=False)
            with pytest.raises(ex.WorkerMismatchError, match="the run was planned with cyltrack"):
                fut.result(timeout=60)


def _sweep_killing(cluster: Any, victim: Any, **kw: Any) -> tuple[pd.DataFrame, list[Any]]:
    """A sweep through ``cluster`` that kills ``victim`` (a process) when the first chunk is
    in; returns the frame and what the scheduler had running on the victim's worker then."""
    from distributed import Client

    running: list[Any] = []
    with Client(cluster.address, timeout="30s", set_as_default=False) as watch:
        names = {p: n for n, p in cluster.workers.items()}

        def progress(done: int, total: int) -> None:
            if done and not running:
                if victim in names:
                    addr = cluster.worker_address(names[victim], watch)
                    running.append(watch.processing([addr])[addr])
                else:
                    running.append(list(watch.processing().values()))
                cluster.kill(victim)

        return run("physical/sinusoid", scheduler=cluster.address, progress=progress,
                   **kw), running


#: four chunks of ~0.2 s of one core each, so the kill finds work on the worker
FAULT = {"n": 400, "controllers": ["asmc-nn"], "vary": "mass=0.2", "seed": 9, "duration": 1.0,
         "chunk": 100}


def test_a_worker_killed_mid_sweep_loses_no_rollout(tmp_path: Path) -> None:
    from dask_cluster import external_cluster

    local = run("physical/sinusoid", **FAULT)
    with external_cluster(tmp_path / "logs", workers=2) as cl:
        got, running = _sweep_killing(cl, cl.workers["w0"], out=tmp_path / "o", **FAULT)
        assert cl.workers["w0"].poll() is not None
    assert running and running[0], "the killed worker was running no chunk"
    pd.testing.assert_frame_equal(got, local, check_exact=True)
    assert len(list((tmp_path / "o" / "chunks" / "asmc-nn").glob("*.json"))) == 4


def test_a_lost_scheduler_keeps_the_finished_chunks_and_says_how_to_resume(
        tmp_path: Path) -> None:
    from cyltrack.sweep.executors import ClusterLostError
    from dask_cluster import external_cluster

    out = tmp_path / "o"
    lost = ("connection to the Dask scheduler .* was lost.*chunks are finished and kept in .*"
            "run the same sweep with the same out again to resume")
    with external_cluster(tmp_path / "logs", workers=1) as cl, \
            pytest.raises(ClusterLostError, match=lost):
        _sweep_killing(cl, cl.scheduler, out=out, **FAULT)
    kept = {p: p.stat().st_mtime_ns for p in (out / "chunks" / "asmc-nn").glob("*.parquet")
            if p.with_suffix(".json").exists()}
    assert 1 <= len(kept) < 4
    notes: list[str] = []
    resumed = run("physical/sinusoid", out=out, notify=notes.append, **FAULT)
    assert notes == []  # the kept chunks are whole and reused, not written again
    assert all(p.stat().st_mtime_ns == t for p, t in kept.items())
    pd.testing.assert_frame_equal(resumed, run("physical/sinusoid", **FAULT),
                                  check_exact=True)


def test_divergence_on_light_plants_is_counted_and_flagged() -> None:
    # joint 3 under s-feedback kd·s with a zero-order hold: Δv = −(kd·dt/m3) v per period, so the
    # sampled loop is unstable when kd·dt/m3 > 2, i.e. m3 < kd·dt/2 = 15 kg for kd = 30 000 N·s/m
    # (the explicit step: the implicit one is stable down to m3 of about half the model's)
    kd3, dt = 30000.0, 1e-3
    m_crit = kd3 * dt / 2
    df = run(SC, 40, controllers=["smc"],
             gains={"smc": {"kd": (500.0, 1000.0, kd3), "switch": "ratio",
                            "discretisation": "explicit"}},
             vary="mass=0.9", seed=1)
    r = df[df.joint == 3]
    div = r.diverged.to_numpy()
    assert 0 < div.sum() < 40
    assert np.all(div[r.m3 < 0.95 * m_crit]) and not np.any(div[r.m3 > 1.05 * m_crit])
    assert r[r.diverged].divergence_reason.str.contains("beyond its bound").all()
    assert (r[r.diverged].divergence_time < 1.0).all()
    assert df[df.diverged][list(BATCH_METRICS)].isna().all().all()
    s = summarize(df)
    assert (s.diverged == div.sum()).all() and np.allclose(s.divergence_rate, div.mean())
    assert np.isfinite(s.rmse_worst).all()


# -- files and resume --------------------------------------------------------------------------
def test_interrupted_sweep_resumes_from_its_chunks(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    kw = {"controllers": ["smc"], "vary": VARY, "seed": 2, "chunk": 5, "out": tmp_path}
    calls = []
    real = mcm.run_chunk

    def counting(task: mcm.ChunkTask) -> pd.DataFrame:
        calls.append(task.start)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(task)

    monkeypatch.setattr(mcm, "run_chunk", counting)
    with pytest.raises(KeyboardInterrupt):
        run(SC, 20, **kw)
    assert len(list((tmp_path / "chunks" / "smc").glob("*.parquet"))) == 2
    assert not (tmp_path / "rollouts.parquet").exists()
    calls.clear()
    resumed = run(SC, 20, resume=True, **kw)
    assert sorted(calls) == [10, 15]  # only the missing chunks ran
    monkeypatch.setattr(mcm, "run_chunk", real)
    fresh = run(SC, 20, controllers=["smc"], vary=VARY, seed=2)
    pd.testing.assert_frame_equal(resumed, fresh, check_exact=True)
    on_disk = pd.read_parquet(tmp_path / "rollouts.parquet")
    pd.testing.assert_frame_equal(on_disk, fresh, check_exact=True)
    assert len(pd.read_csv(tmp_path / "rollouts.csv")) == 60
    assert set(pd.read_csv(tmp_path / "summary.csv").columns) >= {"rmse_p95", "divergence_rate"}
    with pytest.raises(ValueError, match="out: .* other parameters \\(seed: 2 there, 3 now\\)"):
        run(SC, 20, **{**kw, "seed": 3})
    with pytest.raises(ValueError, match="resume: no sweep to resume"):
        run(SC, 20, **{**kw, "out": tmp_path / "empty"}, resume=True)


def test_damaged_or_foreign_chunks_are_recomputed_with_a_message(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import hashlib
    import json

    kw = {"controllers": ["smc"], "vary": VARY, "seed": 3, "chunk": 5, "out": tmp_path}
    fresh = run(SC, 30, **kw)
    d = tmp_path / "chunks" / "smc"
    chunk = {a: d / f"{a:07d}-{a + 5:07d}.parquet" for a in range(0, 30, 5)}
    data = chunk[0].read_bytes()
    chunk[0].write_bytes(data[: len(data) // 2])  # truncated: the checksum tells
    meta5 = json.loads(chunk[5].with_suffix(".json").read_text())
    chunk[5].with_suffix(".json").write_text(json.dumps({**meta5, "sweep": "0" * 64}))
    chunk[10].with_suffix(".json").unlink()  # a write that stopped between file and manifest
    garbage = b"PAR1 not really parquet PAR1"  # a bad file its manifest vouches for
    chunk[15].write_bytes(garbage)
    meta15 = json.loads(chunk[15].with_suffix(".json").read_text())
    chunk[15].with_suffix(".json").write_text(json.dumps(
        {**meta15, "sha256": hashlib.sha256(garbage).hexdigest()}))
    chunk[20].with_suffix(".json").write_text("{not json")
    calls: list[int] = []
    real = mcm.run_chunk

    def counting(task: mcm.ChunkTask) -> pd.DataFrame:
        calls.append(task.start)
        return real(task)

    monkeypatch.setattr(mcm, "run_chunk", counting)
    notes: list[str] = []
    again = run(SC, 30, notify=notes.append, **kw)
    assert sorted(calls) == [0, 5, 10, 15, 20]  # chunk 25 was whole
    why = ["checksum does not match", "belongs to another sweep", "has no manifest",
           "not a readable Parquet file", "manifest cannot be read"]
    assert len(notes) == 5
    for a, needle, note in zip(range(0, 25, 5), why, notes, strict=True):
        assert note.startswith(f"chunk {chunk[a]}: ") and needle in note
        assert note.endswith("; recomputing it")
    pd.testing.assert_frame_equal(again, fresh, check_exact=True)
    calls.clear()
    with pytest.warns(RuntimeWarning, match="is for another chunk"):
        chunk[25].with_suffix(".json").write_text(json.dumps({**meta5, "start": 25}))
        run(SC, 30, **kw)  # the default notice is a warning
    assert calls == [25]


# -- scheduler addresses -----------------------------------------------------------------------
@pytest.mark.parametrize(("address", "needle"), [
    ("tcp://999.1.1.1:1", "not a valid IPv4 address"),
    ("nonsense", "expected PROTOCOL://HOST:PORT"),
    ("tcp://127.0.0.1", "expected PROTOCOL://HOST:PORT"),
    ("tcp://127.0.0.1:0", "port must be an integer in 1..65535"),
    ("tcp://127.0.0.1:99999", "port must be an integer in 1..65535"),
    ("udp://127.0.0.1:8786", "unknown protocol 'udp'"),
    ("tcp://bad_host!:8786", "not a valid host name"),
    ("tcp://[::zz]:8786", "not an IPv6 address"),
])
def test_bad_scheduler_addresses_fail_before_work(address: str, needle: str,
                                                  tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="^scheduler: ") as err:
        run(SC, 5, controllers=["smc"], scheduler=address, out=tmp_path / "o")
    assert needle in str(err.value)
    assert not (tmp_path / "o").exists()


def test_good_scheduler_addresses_pass_the_check() -> None:
    assert check_scheduler_address("127.0.0.1:8786") == "tcp://127.0.0.1:8786"
    for a in ("tcp://localhost:8786", "tls://sched.example.org:8786", "tcp://[::1]:8786",
              "inproc://10.0.0.1/1234/1"):
        assert check_scheduler_address(a) == a


def test_unreachable_scheduler_fails_fast_without_running(tmp_path: Path) -> None:
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="scheduler: could not connect to 'tcp://127.0.0.1:1'"):
        run(SC, 5, controllers=["smc"], scheduler="tcp://127.0.0.1:1", connect_timeout=1.0,
            out=tmp_path)
    assert time.perf_counter() - t0 < 15
    assert not list(tmp_path.glob("chunks/*/*.parquet"))


def test_environment_scheduler_is_used(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "nonsense")
    with pytest.raises(ValueError, match="scheduler: expected PROTOCOL://HOST:PORT"):
        run(SC, 5, controllers=["smc"])
    seen = []

    def local(workers: Any, scheduler: Any, client: Any, timeout: float) -> Any:
        seen.append((workers, scheduler))
        return mcm.ex.LocalExecutor()

    monkeypatch.setattr(mcm, "make_executor", local)
    run(SC, 2, controllers=["smc"], workers=2, chunk=2)  # explicit workers win over the env
    assert seen == [(2, None)]


# -- the command -------------------------------------------------------------------------------
def test_cli_sweep_writes_outputs_and_rejects_bad_input(tmp_path: Path) -> None:
    from cyltrack.cli import app

    runner = CliRunner()
    out = tmp_path / "s"
    res = runner.invoke(app, ["sweep", "physical/disturbance", "--n", "6", "--controllers",
                              "smc,asmc-nn", "--vary", "mass=0.2,dist=0.5:1.5", "--duration",
                              "1", "--chunk", "3", "--out", str(out)])
    assert res.exit_code == 0, res.output
    for f in ("sweep.json", "rollouts.parquet", "rollouts.csv", "summary.csv",
              "figures/rmse_cdf.png", "figures/distributions.png"):
        assert (out / f).is_file(), f
    df = pd.read_parquet(out / "rollouts.parquet")
    assert len(df) == 2 * 6 * 3 and list(dict.fromkeys(df.controller)) == ["smc", "asmc-nn"]
    bad = runner.invoke(app, ["sweep", "physical/disturbance", "--n", "6", "--vary",
                              "mass=2", "--out", str(tmp_path / "b")])
    assert bad.exit_code == 2 and "vary: mass: must be 0 <= r < 1" in bad.output
    bad = runner.invoke(app, ["sweep", "physical/disturbance", "--n", "6", "--scheduler",
                              "tcp://999.1.1.1:1", "--out", str(tmp_path / "b")])
    assert bad.exit_code == 2 and "not a valid IPv4 address" in bad.output
    assert not (tmp_path / "b").exists()


@pytest.mark.parametrize("duration", [5.0, 10.0, 15.0, 20.0, 25.0])
def test_a_sweep_scores_the_window_a_run_scores(duration: float) -> None:
    """physical/mismatch scores 10-20 s: a sweep's runs start their metrics where
    Scenario.score_window starts a run of the same length (the window, or the whole run when
    the run ends before the window does)."""
    from types import SimpleNamespace

    sc = ct.scenarios.get("physical/mismatch")
    assert sc.metrics_window == (10.0, 20.0)
    run_window = sc.score_window(SimpleNamespace(t=np.array([0.0, duration])))  # type: ignore[arg-type]
    assert mcm.window_start(sc, duration) == (0.0 if run_window is None else run_window[0])
