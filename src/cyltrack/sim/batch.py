"""``simulate_batch``: N rollouts across all cores, metrics only.

Rollouts run in groups of ``LANES`` advanced in lockstep (:mod:`cyltrack.sim.lanes`: per control
period the law once for the whole group, its lane ABI, then the plants of the group integrated
together, vectorised across lanes), the groups in a numba ``prange`` over blocks of groups. Each
lane performs the same floating-point operations in the same order as the single-rollout loop of
:func:`cyltrack.simulate` (``rollout_core``), so rollout i equals the single rollout with the same
plant, disturbance scale and seed bit for bit. Inputs that differ per rollout: the plant (masses,
payload, friction), a per-joint multiplier on the disturbance, and the seed (disturbance noise
and measurement noise, drawn exactly as ``simulate`` draws them). Memory is bounded by running
``chunk`` rollouts at a time; no trajectory is stored (the metrics are accumulated as a group
runs).

Metrics, per joint, over t ≥ ``window_start`` (definitions as in :mod:`cyltrack.metrics`): rmse,
max_abs_error, iae, ise, itae, control_energy, rms_tau, peak_tau, chattering. They equal
:func:`core_metrics` over the stored single rollout bit for bit (same terms, same summation order).
A diverged rollout has NaN metrics and is flagged with its time, joint and reason.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import get_num_threads, njit, prange, types

from cyltrack.control.abi import LAW_TYPE
from cyltrack.control.base import Controller
from cyltrack.model.arm import CylindricalArm
from cyltrack.sim.disturbance import MeasurementNoise, sample_disturbances
from cyltrack.sim.kernel import REASONS
from cyltrack.sim.lanes import LANES, rollout_lanes
from cyltrack.sim.result import Result
from cyltrack.sim.simulate import prepare
from cyltrack.validation import FloatArray

if TYPE_CHECKING:
    import pandas as pd

BATCH_METRICS = ("rmse", "max_abs_error", "iae", "ise", "itae", "control_energy", "rms_tau",
                 "peak_tau", "chattering")


@njit(cache=True)
def core_metrics(dt, w0, q, Qd, tau, out):
    """out (9, 3) ← the batch metrics over samples w0 … N−1 (trapezoidal integrals)."""
    n = q.shape[0]
    m = n - w0
    dur = (m - 1) * dt
    for j in range(3):
        se = 0.0
        mx = 0.0
        ia = 0.0
        isq = 0.0
        ita = 0.0
        en = 0.0
        st2 = 0.0
        pk = 0.0
        tv = 0.0
        prev_a = 0.0
        prev_e2 = 0.0
        prev_ta = 0.0
        prev_u2 = 0.0
        for k in range(w0, n):
            e = Qd[k, j] - q[k, j]
            a = abs(e)
            u = tau[k, j]
            se += e * e
            st2 += u * u
            if a > mx:
                mx = a
            if abs(u) > pk:
                pk = abs(u)
            ta = (k - w0) * dt * a
            if k > w0:
                ia += 0.5 * dt * (a + prev_a)
                isq += 0.5 * dt * (e * e + prev_e2)
                ita += 0.5 * dt * (ta + prev_ta)
                en += 0.5 * dt * (u * u + prev_u2)
                tv += abs(u - tau[k - 1, j])
            prev_a = a
            prev_e2 = e * e
            prev_ta = ta
            prev_u2 = u * u
        out[0, j] = math.sqrt(se / m)
        out[1, j] = mx
        out[2, j] = ia
        out[3, j] = isq
        out[4, j] = ita
        out[5, j] = en
        out[6, j] = math.sqrt(st2 / m)
        out[7, j] = pk
        out[8, j] = tv / dur if dur > 0 else 0.0


_V = types.float64[::1]
_M = types.float64[:, ::1]
_M3 = types.float64[:, :, ::1]
BATCH_SIGNATURE = types.void(
    LAW_TYPE, _M, _V, _V, _V, types.float64, types.int64, _M, _M, _M, _M3, _M, _M3, _M3, _V,
    types.int64, _V, _V, _V, types.int64, types.int64, types.int64, _M3, types.int64[:, ::1])


# an explicit signature with the law as a first-class function: compiled once for every law
@njit(BATCH_SIGNATURE, cache=True, parallel=True)
def batch_k(law, P, p_model, gains, state0, dt, substeps, Qd, Qdd, Qddd, D, Dscale, Nq, Nqd,
            tau_limit, delay, q0, qd0, bounds, nd, w0, nblocks, out_metrics, out_status):
    N = P.shape[0]
    groups = (N + LANES - 1) // LANES
    # groups of LANES rollouts (the last one possibly ragged) in ``nblocks`` contiguous blocks
    for b in prange(nblocks):
        for g in range(b * groups // nblocks, (b + 1) * groups // nblocks):
            first = g * LANES
            rollout_lanes(law, P, first, min(LANES, N - first), p_model, gains, state0, dt,
                          substeps, Qd, Qdd, Qddd, D, Dscale, Nq, Nqd, tau_limit, delay, q0, qd0,
                          bounds, nd, w0, out_metrics, out_status)


def result_metrics(res: Result, window_start: float = 0.0) -> FloatArray:
    """The batch metrics (9, 3) of a single rollout's result, by the same compiled code."""
    out = np.empty((len(BATCH_METRICS), 3))
    dt = float(res.config["dt_control"])
    core_metrics(dt, int(round(window_start / dt)), np.ascontiguousarray(res.q),
                 np.ascontiguousarray(res.q_d), np.ascontiguousarray(res.tau), out)
    return out


def simulate_batch(plants: Sequence[CylindricalArm], controller: Controller, reference: Any,
                   duration: float, *, model: CylindricalArm | None = None,
                   seeds: Sequence[int | None] | None = None,
                   disturbance_scale: FloatArray | None = None,
                   disturbances: Sequence[Any] | None = None, window_start: float = 0.0,
                   chunk: int = 512, **kwargs: Any) -> pd.DataFrame:
    """Run one rollout per plant (``model`` is every rollout's nominal arm; default: the first
    plant) and return a frame with one row per rollout × joint: rollout, joint, the metrics
    (``BATCH_METRICS``), diverged, divergence_time, divergence_joint, divergence_reason.

    ``seeds[i]`` and ``disturbance_scale[i]`` (a per-joint multiplier on the disturbance) are the
    rollout's; other keyword arguments are those of :func:`cyltrack.simulate` and are shared.
    ``disturbances[i]`` (instead of a shared ``disturbance``) is rollout i's own disturbance, as
    ``simulate`` takes it (one, a list, or None): each is sampled into its own (n, 3) profile, so
    memory grows by ``chunk`` such profiles.
    """
    if "seed" in kwargs:
        raise ValueError("seed: a batch takes one seed per rollout, as seeds=[...]")
    plants = list(plants)
    N = len(plants)
    if N == 0:
        raise ValueError("plants: need at least one plant")
    for i, p in enumerate(plants):
        if not isinstance(p, CylindricalArm):
            raise ValueError(f"plants[{i}]: expected CylindricalArm, got {type(p).__name__}")
    seeds_l = list(seeds) if seeds is not None else [None] * N
    if len(seeds_l) != N:
        raise ValueError(f"seeds: expected {N} seeds (one per plant), got {len(seeds_l)}")
    scale = (np.ones((N, 3)) if disturbance_scale is None
             else np.asarray(disturbance_scale, dtype=np.float64))
    if scale.shape != (N, 3) or not np.all(np.isfinite(scale)):
        raise ValueError(f"disturbance_scale: expected finite shape ({N}, 3), got {scale.shape}")
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise ValueError(f"chunk: must be an integer >= 1, got {chunk!r}")
    per_rollout = disturbances is not None
    if per_rollout:
        if "disturbance" in kwargs:
            raise ValueError("disturbances: give either one shared disturbance= or one per "
                             "rollout as disturbances=[...], not both")
        dists = list(disturbances)  # type: ignore[arg-type]
        if len(dists) != N:
            raise ValueError(f"disturbances: expected {N} (one per plant), got {len(dists)}")
        kwargs = {**kwargs, "disturbance": dists[0]}
    nominal = model if model is not None else plants[0]
    prep = prepare(plants[0], controller, reference, duration, model=nominal, seed=seeds_l[0],
                   **kwargs)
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
    metrics = np.empty((N, len(BATCH_METRICS), 3))
    status = np.empty((N, 4), dtype=np.int64)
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
        batch_k(controller.law, P, nominal.pack().copy(), controller.gains.pack(), state0,
                prep.dt, prep.substeps, prep.Qd, prep.Qdd, prep.Qddd, D,
                np.ascontiguousarray(scale[a:b]), Nq, Nqd,
                prep.tau_limit, prep.delay, prep.q0, prep.qd0, prep.bounds, nd, w0,
                min(-(-c // LANES), 4 * get_num_threads()), metrics[a:b], status[a:b])
    rows: dict[str, Any] = {
        "rollout": np.repeat(np.arange(N), 3),
        "joint": np.tile(np.arange(1, 4), N),
    }
    for k, name in enumerate(BATCH_METRICS):
        rows[name] = metrics[:, k, :].ravel()
    div = status[:, 1].astype(bool)
    rows["diverged"] = np.repeat(div, 3)
    rows["divergence_time"] = np.repeat(np.where(div, prep.t[np.minimum(status[:, 0], n1 - 1)],
                                                 np.nan), 3)
    rows["divergence_joint"] = np.repeat(np.where(div, status[:, 2], 0), 3)
    rows["divergence_reason"] = np.repeat([REASONS[int(r)] for r in status[:, 3]], 3)
    import pandas as pd  # imported here: pandas costs ~0.4 s of `import cyltrack`

    return pd.DataFrame(rows)
