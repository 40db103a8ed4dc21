"""Monte Carlo sweeps: N randomized rollouts per controller, in chunks, on any executor.

Seeds. Rollout ``i`` of a sweep with root seed ``S`` owns the seed sequence
``SeedSequence(S).spawn(N)[i]`` (built directly as ``SeedSequence(S, spawn_key=(i,))``, which is
the same object, so a chunk needs no knowledge of the others). That child spawns two: the first
seeds a ``Generator`` that draws the rollout's plant and disturbance (always the same 13 uniforms
in the same order, so setting one ``vary`` key does not change what the others draw); the second
gives the integer seed of the simulation's own disturbance and noise generators. A rollout's
inputs, hence its metrics (the batch engine is bit-identical per rollout), depend only on
(S, i, spec, scenario, controller): never on the chunk size, the worker count or the executor.

Every controller sees the same N plants (common random numbers), so their differences are not
sampling noise between controllers.

Onset. The batch engine scales one shared disturbance profile per rollout; a rollout whose onset
differs needs its own profile (drawn onsets are rounded to the control period), so when ``onset``
varies each rollout's shifted disturbance is sampled into its own (n, 3) profile and the chunk is
still one batch (``simulate_batch(disturbances=...)``), 256 profiles in memory at a time.

Files (``out`` given): ``sweep.json`` (the parameters and the cyltrack version),
``chunks/<controller>/<a>-<b>.parquet`` (rollouts a … b − 1, written atomically as each chunk
finishes: an interrupted sweep keeps them, and running again with the same parameters and
``out`` runs only the missing chunks) each with its manifest ``<a>-<b>.json`` (written after
it: the sweep's identity, the SHA-256 of sweep.json's parameters; controller, start, stop; the
row count; the SHA-256 of the Parquet file), then ``rollouts.parquet``, ``rollouts.csv`` and
``summary.csv``. On resume a chunk is reused only if its manifest reads, matches this sweep and
chunk, and its file has that checksum and those rollouts; any other chunk (corrupt, truncated,
from another sweep, or without a manifest) is recomputed, with a message naming it and why.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import math
import os
import threading
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cyltrack import control, validation
from cyltrack.sim.batch import BATCH_METRICS, simulate_batch
from cyltrack.sim.disturbance import MeasurementNoise
from cyltrack.sweep import executors as ex
from cyltrack.sweep.spec import VarySpec, parse

if TYPE_CHECKING:
    import pandas as pd

    from cyltrack.sim.result import BatchResult

DEFAULT_CONTROLLERS = ("asmc-nn", "smc", "fsmc")
#: what a sweep varies when neither the scenario nor ``vary`` says: ±20 % on masses and I3
DEFAULT_VARY = "mass=0.2,inertia=0.2"
DEFAULT_CHUNK = 250
#: the per-rollout draws recorded next to the metrics
DRAW_COLUMNS = ("m1", "m2", "m3", "I3", "payload", "viscous_1", "viscous_2", "viscous_3",
                "coulomb_1", "coulomb_2", "coulomb_3", "dist_scale", "onset", "sim_seed")
SUMMARY_METRICS = ("rmse", "max_abs_error", "itae", "control_energy", "peak_tau")

# the compiled batch kernel runs on every core already; two threads of one process (a Dask
# worker with several threads) must not launch it at once
_BATCH_LOCK = threading.Lock()


def rollout_seeds(seed: int, index: int) -> tuple[np.random.Generator, int]:
    """(generator of rollout ``index``'s draws, integer seed of its simulation)."""
    # the two children SeedSequence(seed, spawn_key=(index,)).spawn(2) would give, built
    # directly (the same streams, one SeedSequence fewer per rollout)
    draws = np.random.SeedSequence(seed, spawn_key=(index, 0))
    sim = np.random.SeedSequence(seed, spawn_key=(index, 1))
    return np.random.default_rng(draws), int(sim.generate_state(1, np.uint64)[0])


@dataclass(frozen=True)
class Draw:
    """One rollout's randomized inputs."""

    plant: Any
    dist_scale: float
    onset: float | None
    sim_seed: int

    def row(self) -> dict[str, float]:
        """The draws as DRAW_COLUMNS without sim_seed (a uint64, kept exact elsewhere)."""
        p = self.plant.params
        r: dict[str, float] = {"m1": p.m1, "m2": p.m2, "m3": p.m3, "I3": p.I3,
                               "payload": p.payload}
        for kind in ("viscous", "coulomb"):
            for j in range(3):
                r[f"{kind}_{j + 1}"] = getattr(p, kind)[j]
        r["dist_scale"] = self.dist_scale
        r["onset"] = math.nan if self.onset is None else self.onset
        return r


def _uniform(u: float, rng_: tuple[float, float]) -> float:
    lo, hi = rng_
    return lo + (hi - lo) * u


def draw(spec: VarySpec, base_plant: Any, seed: int, index: int, dt: float = 1e-3) -> Draw:
    """Rollout ``index``'s plant, disturbance multiplier, onset and simulation seed.

    u = 13 uniforms on [0, 1) from the rollout's generator, used as: u0–u2 masses, u3 I3,
    u4 payload, u5–u7 viscous, u8–u10 Coulomb, u11 disturbance scale, u12 onset.
    """
    rng, sim_seed = rollout_seeds(seed, index)
    u = rng.random(13).tolist()  # Python floats: the plant's validation is faster on them
    p = base_plant.params
    changes: dict[str, Any] = {}
    if spec.mass is not None:
        for k, name in enumerate(("m1", "m2", "m3")):
            changes[name] = getattr(p, name) * (1.0 + spec.mass * (2.0 * u[k] - 1.0))
    if spec.inertia is not None:
        changes["I3"] = p.I3 * (1.0 + spec.inertia * (2.0 * u[3] - 1.0))
    if spec.payload is not None:
        changes["payload"] = _uniform(u[4], spec.payload)
    if spec.viscous is not None:
        changes["viscous"] = tuple(_uniform(u[5 + j], spec.viscous) for j in range(3))
    if spec.coulomb is not None:
        changes["coulomb"] = tuple(_uniform(u[8 + j], spec.coulomb) for j in range(3))
    scale = 1.0 if spec.dist is None else _uniform(u[11], spec.dist)
    onset = None
    if spec.onset is not None:
        onset = round(_uniform(u[12], spec.onset) / dt) * dt
    plant = type(base_plant)(p, **changes) if changes else base_plant
    return Draw(plant=plant, dist_scale=scale, onset=onset, sim_seed=sim_seed)


def _shift_onset(disturbance: Any, onset: float) -> Any:
    items = disturbance if isinstance(disturbance, list | tuple) else [disturbance]
    out = []
    for d in items:
        delta = onset - d.onset
        changes: dict[str, Any] = {"onset": onset}
        if getattr(d, "end", None) is not None:
            changes["end"] = d.end + delta
        out.append(dataclasses.replace(d, **changes))
    return out if isinstance(disturbance, list | tuple) else out[0]


@dataclass(frozen=True)
class ChunkTask:
    """Rollouts ``start`` … ``stop − 1`` of one controller: everything a worker needs."""

    scenario: Any
    controller: str
    gains: Mapping[str, Any]
    spec: VarySpec
    seed: int
    start: int
    stop: int
    duration: float
    window_start: float
    options: Mapping[str, Any] = field(default_factory=dict)
    #: the controller's name as another process resolves it (:func:`cyltrack.control.qualified`:
    #: ``module:Class`` for a law registered in this process); empty: ``controller``
    law: str = ""


def chunk_batch(task: ChunkTask, save: str = "metrics") -> tuple[BatchResult, list[Draw]]:
    """Simulate one chunk as one batch: the :class:`~cyltrack.sim.result.BatchResult` (rollout
    k of it is the sweep's rollout ``task.start + k``) and the chunk's draws. ``save`` as for
    :func:`cyltrack.simulate_batch`."""
    sc = task.scenario
    ctrl = control.make(task.law or task.controller, **dict(task.gains))
    kw = dict(sc.run_kwargs())
    kw.pop("seed", None)  # each rollout has its own (rollout_seeds)
    kw.update(task.options)
    dt = float(kw.get("dt_control", 1e-3))
    spec = task.spec
    if spec.noise_q is not None or spec.noise_qd is not None:
        kw["noise"] = MeasurementNoise(q_std=(spec.noise_q or 0.0,) * 3,
                                       qd_std=(spec.noise_qd or 0.0,) * 3)
    draws = [draw(spec, sc.plant, task.seed, i, dt) for i in range(task.start, task.stop)]
    bkw: dict[str, Any] = {}
    if spec.onset is not None:
        # each rollout its own onset: its own sampled profile, all in one batch (in inner chunks
        # of 256, 256 profiles of (n, 3) at a time)
        shared = kw.pop("disturbance")
        # (every draw has an onset when spec.onset is set; `or` only satisfies the type)
        bkw = {"disturbances": [_shift_onset(shared, d.onset or 0.0) for d in draws],
               "chunk": 256}
    with _BATCH_LOCK:
        res = simulate_batch([d.plant for d in draws], ctrl, sc.reference, task.duration,
                             seeds=[d.sim_seed for d in draws],
                             disturbance_scale=np.array([[d.dist_scale] * 3 for d in draws]),
                             window_start=task.window_start, save=save, **bkw, **kw)
    return res, draws


def run_chunk(task: ChunkTask) -> pd.DataFrame:
    """Simulate one chunk; one row per rollout × joint: controller, rollout (the sweep's index),
    joint, the batch metrics and divergence flags, and the rollout's draws (``DRAW_COLUMNS``)."""
    import pandas as pd

    res, draws = chunk_batch(task)
    df = res.to_frame()
    df["rollout"] = df["rollout"].to_numpy() + task.start
    rows = pd.DataFrame([d.row() for d in draws]).loc[df["rollout"] - task.start]
    df = pd.concat([df, rows.reset_index(drop=True)], axis=1)
    df.insert(0, "controller", task.controller)
    df["sim_seed"] = np.array([draws[r - task.start].sim_seed for r in df["rollout"]],
                              dtype=np.uint64)
    return df


# --------------------------------------------------------------------------------------------
def summarize(df: pd.DataFrame) -> pd.DataFrame:
    """Per controller × joint: n, diverged, divergence_rate, and for each of
    ``SUMMARY_METRICS`` the median, 95th percentile (linear interpolation) and worst (max) over
    the rollouts that did not diverge (NaN if all did)."""
    import pandas as pd

    rows = []
    for (name, joint), g in df.groupby(["controller", "joint"], sort=False):
        ok = g[~g["diverged"]]
        r: dict[str, Any] = {"controller": name, "joint": int(joint), "n": len(g),
                             "diverged": int(g["diverged"].sum()),
                             "divergence_rate": float(g["diverged"].mean())}
        for m in SUMMARY_METRICS:
            x = ok[m].to_numpy()
            r[f"{m}_median"] = float(np.median(x)) if x.size else math.nan
            r[f"{m}_p95"] = float(np.percentile(x, 95)) if x.size else math.nan
            r[f"{m}_worst"] = float(np.max(x)) if x.size else math.nan
        rows.append(r)
    return pd.DataFrame(rows)


def _positive_int(name: str, value: Any) -> int:
    return validation.integer(name, value, minimum=1)


def resolve_scenario(scenario: Any) -> Any:
    """A Scenario from an id (or, where the scenarios layer offers ``resolve``, a TOML path)."""
    if not isinstance(scenario, str):
        for attr in ("id", "plant", "reference", "duration", "run_kwargs"):
            if not hasattr(scenario, attr):
                raise ValueError(f"scenario: expected an id or a Scenario, got "
                                 f"{type(scenario).__name__} (no {attr!r})")
        return scenario
    from cyltrack import scenarios  # here: loading the scenario files is the caller's cost

    get = getattr(scenarios, "resolve", scenarios.get)
    return get(scenario)


def resolve_spec(sc: Any, vary: str | Mapping[str, Any] | VarySpec | None) -> VarySpec:
    """The scenario's ``[vary]`` (if any) overridden key by key by ``vary``; DEFAULT_VARY when
    neither says anything."""
    base = getattr(sc, "vary", None)
    spec = parse(base).merged(parse(vary)) if base else parse(vary)
    if not spec.as_dict():
        spec = parse(DEFAULT_VARY)
    if spec.onset is not None and getattr(sc, "disturbance", None) is None:
        raise ValueError(f"vary: onset: scenario {sc.id!r} has no disturbance to shift")
    return spec


def window_start(sc: Any, duration: float) -> float:
    """Where the batch engine starts a run's metrics: the scenario's score window's start, or 0
    (the whole run) where it has none or a run of ``duration`` ends before the window does:
    :meth:`cyltrack.scenarios.loader.Scenario.score_window`'s rule, so a sweep scores what
    ``cyltrack run`` scores."""
    win = getattr(sc, "metrics_window", None)
    return float(win[0]) if win is not None and duration >= win[1] - 1e-9 else 0.0


@dataclass
class Plan:
    """A validated sweep: its tasks and identity (what resume compares)."""

    tasks: list[ChunkTask]
    manifest: dict[str, Any]


def plan(scenario: Any, n: int, *, controllers: Sequence[str] | None = None,
         gains: Mapping[str, Mapping[str, Any]] | None = None,
         vary: str | Mapping[str, Any] | VarySpec | None = None, seed: int = 0,
         chunk: int = DEFAULT_CHUNK, duration: float | None = None,
         options: Mapping[str, Any] | None = None) -> Plan:
    """Validate a sweep and split it into chunk tasks (no simulation). ``controllers`` and
    ``gains`` default to the scenario's (``controllers``, ``gains``), else DEFAULT_CONTROLLERS
    with their default gains."""
    sc = resolve_scenario(scenario)
    n = _positive_int("n", n)
    chunk = _positive_int("chunk", chunk)
    validation.integer("seed", seed, minimum=0)
    if controllers is None:
        controllers = getattr(sc, "controllers", None) or DEFAULT_CONTROLLERS
    names = [controllers] if isinstance(controllers, str) else list(controllers)
    if not names:
        raise ValueError("controllers: need at least one controller name")
    if len(set(names)) != len(names):
        raise ValueError(f"controllers: names repeat in {names}")
    if gains is None:
        gains = {k: v for k, v in (getattr(sc, "gains", None) or {}).items() if k in names}
    gains = dict(gains)
    unknown = sorted(set(gains) - set(names))
    if unknown:
        raise ValueError(f"gains: given for controller(s) {unknown} not in the sweep {names}")
    for name in names:
        control.make(name, **dict(gains.get(name, {})))  # unknown names / bad gains raise here
    dur = validation.positive("duration", sc.duration if duration is None else duration)
    spec = resolve_spec(sc, vary)
    w0 = window_start(sc, dur)
    opts = dict(options or {})
    tasks = [ChunkTask(sc, name, dict(gains.get(name, {})), spec, int(seed), a, min(n, a + chunk),
                       dur, w0, opts, control.qualified(name))
             for name in names for a in range(0, n, chunk)]
    import cyltrack

    manifest = {"scenario": sc.id, "version": cyltrack.__version__,
                "scenario_sha256": hashlib.sha256(repr(sc).encode()).hexdigest(),
                "n": n, "controllers": names,
                "gains": {k: {g: list(x) if isinstance(x, tuple) else x for g, x in v.items()}
                          for k, v in gains.items()},
                "vary": spec.as_dict(), "seed": int(seed), "chunk": chunk, "duration": dur,
                "window_start": w0, "options": repr(sorted(opts.items()))}
    return Plan(tasks, manifest)


def chunk_path(out: Path, task: ChunkTask) -> Path:
    slug = task.controller.replace("/", "_")
    return out / "chunks" / slug / f"{task.start:07d}-{task.stop:07d}.parquet"


def sweep_identity(manifest: Mapping[str, Any]) -> str:
    """SHA-256 of a sweep's parameters (sweep.json's content, keys sorted): what a chunk's
    manifest names as the sweep it belongs to."""
    return hashlib.sha256(json.dumps(manifest, sort_keys=True).encode()).hexdigest()


def _chunk_meta(task: ChunkTask, sweep: str) -> dict[str, Any]:
    return {"sweep": sweep, "controller": task.controller, "start": task.start,
            "stop": task.stop, "rows": 3 * (task.stop - task.start)}


def _prepare_out(out: Path, manifest: dict[str, Any], resume: bool) -> None:
    path = out / "sweep.json"
    if path.exists():
        old = json.loads(path.read_text())
        diff = [k for k in manifest if old.get(k) != manifest[k]]
        if diff:
            k = diff[0]
            raise ValueError(f"out: {out} holds a sweep with other parameters ({k}: "
                             f"{old.get(k)!r} there, {manifest[k]!r} now); use another --out "
                             f"or remove it")
    elif resume:
        raise ValueError(f"resume: no sweep to resume in {out} (no sweep.json)")
    else:
        out.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(manifest, indent=2))


def _write_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.tmp{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def write_chunk(out: Path, task: ChunkTask, df: pd.DataFrame, sweep: str) -> None:
    """The chunk's Parquet file, then its manifest (each atomically): a chunk whose manifest
    is missing was not finished."""
    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    data = buf.getvalue()
    path = chunk_path(out, task)
    _write_atomic(path, data)
    meta = {**_chunk_meta(task, sweep), "sha256": hashlib.sha256(data).hexdigest()}
    _write_atomic(path.with_suffix(".json"), json.dumps(meta, indent=1).encode())


def read_chunk(out: Path, task: ChunkTask, sweep: str) -> tuple[pd.DataFrame | None, str]:
    """A finished chunk's frame, or None and why it cannot be reused ("" when it is simply not
    there)."""
    import pandas as pd

    path = chunk_path(out, task)
    if not path.exists():
        return None, ""
    try:
        meta = json.loads(path.with_suffix(".json").read_text())
    except FileNotFoundError:
        return None, "it has no manifest (an unfinished write, or a sweep from before manifests)"
    except (OSError, ValueError) as exc:
        return None, f"its manifest cannot be read ({type(exc).__name__}: {exc})"
    if not isinstance(meta, dict):
        return None, "its manifest is not a JSON object"
    for k, v in _chunk_meta(task, sweep).items():
        if meta.get(k) != v:
            what = "belongs to another sweep" if k == "sweep" else "is for another chunk"
            return None, f"its manifest {what} ({k}: {meta.get(k)!r}, expected {v!r})"
    try:
        data = path.read_bytes()
    except OSError as exc:
        return None, f"it cannot be read ({exc})"
    if hashlib.sha256(data).hexdigest() != meta.get("sha256"):
        return None, "its checksum does not match its manifest (the file changed or is corrupt)"
    try:
        df = pd.read_parquet(io.BytesIO(data))
    except Exception as exc:  # pyarrow raises several types for a damaged file
        return None, f"it is not a readable Parquet file ({type(exc).__name__}: {exc})"
    rollouts = df["rollout"].to_numpy() if "rollout" in df else np.array([])
    if (len(df) != meta["rows"] or rollouts.min(initial=task.stop) < task.start
            or rollouts.max(initial=task.start) >= task.stop
            or set(df.get("controller", [])) != {task.controller}):
        return None, (f"its rows are not rollouts {task.start}-{task.stop - 1} of "
                      f"{task.controller!r}")
    return df, ""


def make_executor(workers: int | None, scheduler: str | None, client: Any,
                  connect_timeout: float) -> ex.Executor:
    if client is not None:
        return ex.DaskExecutor(client=client)
    if scheduler is not None:
        return ex.DaskExecutor(scheduler, timeout=connect_timeout)
    if workers is not None:
        return ex.ProcessExecutor(workers)
    return ex.LocalExecutor()


def run(scenario: Any, n: int, *, controllers: Sequence[str] | None = None,
        gains: Mapping[str, Mapping[str, Any]] | None = None,
        vary: str | Mapping[str, Any] | VarySpec | None = None, seed: int = 0,
        workers: int | None = None, scheduler: str | None = None, client: Any = None,
        out: str | Path | None = None, resume: bool = False, chunk: int = DEFAULT_CHUNK,
        duration: float | None = None, connect_timeout: float = 5.0,
        progress: Callable[[int, int], None] | None = None,
        notify: Callable[[str], None] | None = None,
        **options: Any) -> pd.DataFrame:
    """Run a Monte Carlo sweep and return its per-rollout frame.

    ``scenario`` is a scenario id or a Scenario; ``n`` rollouts per controller in ``controllers``
    (with optional ``gains[name]`` overrides; both default as in :func:`plan`), varied by
    ``vary`` (see :mod:`.spec`) from the root ``seed``. Executor: ``client`` (a
    ``distributed.Client``), else ``scheduler`` (an address; default the
    ``DASK_SCHEDULER_ADDRESS`` environment variable), else ``workers`` local processes, else
    this process. ``duration`` overrides the scenario's; other keyword
    arguments go to :func:`cyltrack.simulate_batch` for every rollout. ``progress(done, total)``
    is called with rollout counts as chunks finish. With ``out`` the files of the module
    docstring are written and a previous run with the same parameters is resumed (``resume=True``
    demands one); ``notify(message)`` hears of each finished chunk that cannot be reused and is
    run again (default: a ``RuntimeWarning``). A Dask cluster lost mid-run raises
    :class:`~cyltrack.sweep.executors.ClusterLostError` saying what is kept and how to
    resume. Frame: controller, rollout, joint, the batch metrics, diverged,
    divergence_time/joint/reason, and the draws (``DRAW_COLUMNS``); diverged rollouts have NaN
    metrics and are never an error.
    """
    if workers is not None:
        workers = _positive_int("workers", workers)
    if scheduler is None and client is None and workers is None:
        scheduler = os.environ.get("DASK_SCHEDULER_ADDRESS") or None
    if scheduler is not None:
        scheduler = ex.check_scheduler_address(scheduler)
    if sum(x is not None for x in (workers, scheduler, client)) > 1:
        raise ValueError("workers: give at most one of workers, scheduler and client")
    if not (isinstance(connect_timeout, int | float) and connect_timeout > 0):
        raise ValueError(f"connect_timeout: must be > 0 s, got {connect_timeout!r}")
    p = plan(scenario, n, controllers=controllers, gains=gains, vary=vary, seed=seed,
             chunk=chunk, duration=duration, options=options)
    import pandas as pd

    results: dict[tuple[str, int], pd.DataFrame] = {}
    out_dir = Path(out) if out is not None else None
    sweep = sweep_identity(p.manifest)
    if notify is None:
        def notify(msg: str) -> None:
            warnings.warn(msg, RuntimeWarning, stacklevel=3)
    if out_dir is not None:
        _prepare_out(out_dir, p.manifest, resume)
        for t in p.tasks:
            df, why = read_chunk(out_dir, t, sweep)
            if df is not None:
                results[(t.controller, t.start)] = df
            elif why:
                notify(f"chunk {chunk_path(out_dir, t)}: {why}; recomputing it")
    elif resume:
        raise ValueError("resume: needs out (the directory of the sweep to resume)")
    todo = [t for t in p.tasks if (t.controller, t.start) not in results]
    total = sum(t.stop - t.start for t in p.tasks)
    done = total - sum(t.stop - t.start for t in todo)
    if progress is not None:
        progress(done, total)
    if todo:
        executor = make_executor(workers, scheduler, client, float(connect_timeout))
        try:
            executor.check_workers(sorted({t.law or t.controller for t in todo}))
            for t, df in executor.map(run_chunk, todo):
                if out_dir is not None:
                    write_chunk(out_dir, t, df, sweep)
                results[(t.controller, t.start)] = df
                done += t.stop - t.start
                if progress is not None:
                    progress(done, total)
        except ex.ClusterLostError as exc:
            kept = (f"{len(results)} of {len(p.tasks)} chunks are finished and kept in "
                    f"{out_dir}: run the same sweep with the same out again to resume (on a "
                    f"cluster that answers, or without a scheduler to finish here)"
                    if out_dir is not None else "nothing is kept (no out given)")
            raise ex.ClusterLostError(f"{exc}; {kept}") from None
        finally:
            executor.close()
    frame = pd.concat([results[(t.controller, t.start)] for t in p.tasks], ignore_index=True)
    if out_dir is not None:
        frame.to_parquet(out_dir / "rollouts.parquet", index=False)
        frame.to_csv(out_dir / "rollouts.csv", index=False)
        summarize(frame).to_csv(out_dir / "summary.csv", index=False)
    return frame


__all__ = ["BATCH_METRICS", "DEFAULT_CONTROLLERS", "DEFAULT_VARY", "DRAW_COLUMNS", "ChunkTask",
           "Draw", "Plan", "draw", "plan", "read_chunk", "rollout_seeds", "run", "run_chunk",
           "summarize", "sweep_identity", "write_chunk"]
