"""``simulate_batch``: N rollouts across all cores, the metrics saved (and, if asked, the
trajectories).

Rollouts run in groups of ``LANES`` advanced in lockstep by the engine
(:mod:`cyltrack.sim.engine`, the same source a single rollout runs with one lane), the groups in
a numba ``prange`` over blocks of groups. Rollout i equals the single rollout with the same
plant, disturbance scale and seed bit for bit. Inputs that differ per rollout: the plant
(masses, payload, friction, and every limit it carries: ``saturation="arm"`` clips each rollout
to its own plant's ``tau_max``; its joint limits, end stops and the divergence bounds derived
from them are its own), a per-joint multiplier on the disturbance, the disturbance itself
(``disturbances=``), and the seed (disturbance noise and measurement noise, drawn exactly as
``simulate`` draws them). Memory is bounded by running ``chunk`` rollouts at a time; with
``save="metrics"`` (the default) no trajectory is stored: the metrics are accumulated as a group
runs.

Metrics, per joint, over t ≥ ``window_start`` (definitions as in :mod:`cyltrack.metrics`): rmse,
max_abs_error, iae, ise, itae, control_energy, rms_tau, peak_tau, chattering
(:data:`BATCH_METRICS`). A diverged rollout has NaN metrics and is flagged with its time, joint
and reason. Each rollout's joint-limit events (``BatchResult.events``) are counted over the whole
run, as a single rollout's.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from numba import get_num_threads

from cyltrack import validation as v
from cyltrack.control.base import Controller
from cyltrack.model.arm import CylindricalArm
from cyltrack.sim import warmup
from cyltrack.sim.disturbance import MeasurementNoise, check_disturbances, sample_disturbances
from cyltrack.sim.engine import (
    BATCH_METRICS,
    LANES,
    REASONS,
    SAVE,
    batch_rollouts,
    compiled,
    trajectory_metrics,
)
from cyltrack.sim.result import BatchResult, Result
from cyltrack.sim.simulate import check_size, prepare
from cyltrack.validation import FloatArray


def result_metrics(res: Result, window_start: float = 0.0) -> FloatArray:
    """The batch metrics (9, 3) of a single rollout's result, by the engine's own accumulator
    (:func:`cyltrack.sim.engine.trajectory_metrics`)."""
    out = np.empty((len(BATCH_METRICS), 3))
    dt = float(res.config["dt_control"])
    trajectory_metrics(dt, int(round(window_start / dt)), np.ascontiguousarray(res.q),
                       np.ascontiguousarray(res.q_d), np.ascontiguousarray(res.tau), out)
    return out


def simulate_batch(plants: Sequence[CylindricalArm], controller: Controller, reference: Any,
                   duration: float, *, nominal: CylindricalArm | None = None,
                   seeds: Sequence[int | None] | None = None,
                   disturbance_scale: FloatArray | None = None,
                   disturbances: Sequence[Any] | None = None, window_start: float = 0.0,
                   chunk: int = 512, save: str = "metrics", **kwargs: Any) -> BatchResult:
    """Run one rollout per plant and return a :class:`~cyltrack.sim.result.BatchResult`.

    ``nominal`` is every rollout's nominal arm, the model the controller is given (default: the
    nominal arm ``CylindricalArm()``, never one of the perturbed plants). ``model=`` is its
    deprecated name. ``seeds[i]`` and ``disturbance_scale[i]`` (a per-joint multiplier on the
    disturbance) are the rollout's; other keyword arguments are those of
    :func:`cyltrack.simulate` and are shared. ``disturbances[i]`` (instead of a shared
    ``disturbance``) is rollout i's own disturbance, as ``simulate`` takes it (one, a list, or
    None): each is sampled into its own (n, 3) profile, so memory grows by ``chunk`` such
    profiles. ``save``: ``"metrics"`` (accumulated online, no trajectory stored), ``"trajectory"``
    or ``"both"`` (every rollout's trajectory kept: N × (n + 1) × (12 + n_diag) doubles).
    """
    if "model" in kwargs:
        if nominal is not None:
            raise ValueError("nominal: give nominal= or its deprecated name model=, not both")
        warnings.warn("simulate_batch(model=...) is deprecated: use nominal=",
                      DeprecationWarning, stacklevel=2)
        nominal = kwargs.pop("model")
    if "seed" in kwargs:
        raise ValueError("seed: a batch takes one seed per rollout, as seeds=[...]")
    if not isinstance(save, str) or save not in SAVE:
        raise ValueError(f"save: must be one of {list(SAVE)}, got {save!r}")
    plants = list(plants)
    N = len(plants)
    if N == 0:
        raise ValueError("plants: need at least one plant")
    for i, p in enumerate(plants):
        if not isinstance(p, CylindricalArm):
            raise v.ArgumentTypeError(f"plants[{i}]: expected CylindricalArm, got "
                                      f"{type(p).__name__}")
    if nominal is None:
        nominal = CylindricalArm()
    elif not isinstance(nominal, CylindricalArm):
        raise v.ArgumentTypeError(f"nominal: expected CylindricalArm or None, got "
                                  f"{type(nominal).__name__}")
    seeds_l = list(seeds) if seeds is not None else [None] * N
    if len(seeds_l) != N:
        raise ValueError(f"seeds: expected {N} seeds (one per plant), got {len(seeds_l)}")
    seeds_l = [v.seed(f"seeds[{i}]", s) for i, s in enumerate(seeds_l)]
    if disturbance_scale is None:
        scale = np.ones((N, 3))
    else:
        raw = np.asarray(disturbance_scale)
        if raw.dtype.kind not in "iuf":
            raise v.ArgumentTypeError(f"disturbance_scale: expected ({N}, 3) real numbers, got "
                                      f"dtype {raw.dtype}")
        scale = raw.astype(np.float64)
    if scale.shape != (N, 3) or not np.all(np.isfinite(scale)):
        raise ValueError(f"disturbance_scale: expected finite shape ({N}, 3), got {scale.shape}")
    chunk = v.integer("chunk", chunk, minimum=1)
    window_start = v.nonnegative("window_start", window_start)
    per_rollout = disturbances is not None
    if per_rollout:
        if "disturbance" in kwargs:
            raise ValueError("disturbances: give either one shared disturbance= or one per "
                             "rollout as disturbances=[...], not both")
        dists = list(disturbances)  # type: ignore[arg-type]
        if len(dists) != N:
            raise ValueError(f"disturbances: expected {N} (one per plant), got {len(dists)}")
        for i, d in enumerate(dists):
            check_disturbances(d, f"disturbances[{i}]")
        kwargs = {**kwargs, "disturbance": dists[0]}
    prep = prepare(plants[0], controller, reference, duration, nominal=nominal, seed=seeds_l[0],
                   **kwargs)
    keep = save in ("trajectory", "both")
    check_size(prep.t.shape[0], prep.substeps, diag=len(controller.diag_names),
               noise=kwargs.get("noise") is not None, reference=reference,
               disturbance=kwargs.get("disturbance"), runs=N if keep else 0,
               profiles=min(chunk, N) if disturbances is not None else 1)
    if prep.controller is not None:
        controller = prep.controller  # as it runs on this reference (Controller.for_run)
    w0 = int(round(window_start / prep.dt))
    if not 0 <= w0 < prep.t.shape[0] - 1:
        raise ValueError(f"window_start: must lie in [0, {duration}) s, got {window_start}")
    noise: MeasurementNoise | None = kwargs.get("noise")
    dist = kwargs.get("disturbance")
    random_dist = per_rollout or (dist is not None and any(
        type(d).__name__ == "BandLimitedNoise"
        for d in ([dist] if not isinstance(dist, Sequence) else dist)))
    n1 = prep.t.shape[0]
    state0 = np.ascontiguousarray(controller.initial_state(nominal.params, prep.dt),
                                  dtype=np.float64)
    nd = len(controller.diag_names)
    keep_metrics = save in ("metrics", "both")
    keep_traj = save in ("trajectory", "both")
    # what is not saved is passed with 0 rows, which the engine reads as "not saved"
    metrics = np.full((N if keep_metrics else 0, len(BATCH_METRICS), 3), np.nan)
    status = np.empty((N, 4), dtype=np.int64)
    events = np.zeros((N, 3, 3))
    # each plant's own saturation, divergence bounds, joint limits and end stops
    limits = prep.limits_for_many(plants, nominal)
    R = N if keep_traj else 0
    traj = [np.empty((R, n1, 3)) for _ in range(4)] + [np.empty((R, n1, nd))]
    warmup.wait("batch")  # a warm-up process may be compiling it
    engine = compiled(batch_rollouts)
    warmup.wait(warmup.law_item(controller.name))
    p_model = nominal.pack().copy()
    gains = controller.law_gains()
    for a in range(0, N, chunk):
        b = min(N, a + chunk)
        c = b - a
        P = np.ascontiguousarray(np.stack([p.pack() for p in plants[a:b]]))
        # a shared deterministic disturbance is passed once, not c copies of (n1, 3): the kernel
        # applies each rollout's scale as it adds it (the same product as base · scale here)
        shared = not random_dist
        D = np.ascontiguousarray(prep.D[None]) if shared else np.empty((c, n1, 3))
        Nq = np.zeros((c if noise is not None else 0, n1, 3))
        Nqd = np.zeros_like(Nq)
        for i in range(0 if shared and noise is None else c):
            ss = np.random.SeedSequence(seeds_l[a + i])
            rng_d, rng_n = (np.random.default_rng(s) for s in ss.spawn(2))
            if per_rollout:
                try:
                    D[i] = sample_disturbances(dists[a + i], prep.t, rng_d)
                except ValueError as exc:
                    raise ValueError(f"disturbances[{a + i}]: {exc}") from None
            elif random_dist:
                D[i] = sample_disturbances(dist, prep.t, rng_d)
            if noise is not None:
                Nq[i], Nqd[i] = noise.sample(n1, rng_n)
        rec = [tr[a:b] for tr in traj]
        engine(controller.law, P, p_model, gains, state0, prep.dt, prep.substeps,
               (prep.Qd, prep.Qdd, prep.Qddd), D, np.ascontiguousarray(scale[a:b]), (Nq, Nqd),
               limits[a:b], prep.delay, prep.q0, prep.qd0, nd, w0,
               min(-(-c // LANES), 4 * get_num_threads()), metrics[a:b], status[a:b],
               events[a:b], tuple(rec[:4]), rec[4])
    div = status[:, 1].astype(bool)
    return BatchResult(
        metrics=metrics if keep_metrics else None, status=status,
        divergence_time=np.where(div, prep.t[np.minimum(status[:, 0], n1 - 1)], np.nan),
        divergence_reason=tuple(REASONS[int(r)] for r in status[:, 3]),
        plants=tuple(plants), seeds=tuple(seeds_l), disturbance_scale=scale,
        window_start=float(w0 * prep.dt), config={**prep.config, "seed": None, "plant": None},
        t=prep.t, q_d=prep.Qd, trajectories=None if not keep_traj else dict(zip(
            ("q", "qd", "tau", "tau_cmd"), traj[:4], strict=True)),
        diag=None if not keep_traj else {name: traj[4][:, :, i]
                                         for i, name in enumerate(controller.diag_names)},
        events=events, limits=limits)
