"""What a rollout returns: the recorded signals, the divergence flag, and the configuration.

========  ==========  ===============================================================
field     shape       meaning (units as in cyltrack.model: rad, m; N·m, N)
========  ==========  ===============================================================
t         (N,)        sample times t_k = k·dt, s
q, qd     (N, 3)      true joint state at t_k
q_d …     (N, 3)      reference q_d, q̇_d, q̈_d at t_k
e         (N, 3)      tracking error q_d − q
tau       (N, 3)      torque applied over [t_k, t_k+1) (after delay and saturation)
tau_cmd   (N, 3)      torque the law commanded at t_k
d         (N, 3)      disturbance added to the plant's input at t_k
diag      dict        the law's reported internals, name → (N,) (e.g. s1, tau_nn1, W_norm)
delta     (N, 3)      the true lumped uncertainty Δ the nominal model misses, for the sliding-mode
                      laws (cyltrack.sim.uncertainty); None for the others
========  ==========  ===============================================================

A diverged run keeps only the rows before the divergence (no NaN reaches a metric or a plot);
``divergence`` says when, on which joint and why. ``limit_events`` lists each joint that left
the plant's joint limits [q_min, q_max]: when first, how deep, and for what fraction of the
recorded samples (a run is not stopped for it: the divergence bounds lie a whole range beyond).
"""

from __future__ import annotations

import dataclasses
import functools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cyltrack import validation as v
from cyltrack.validation import FloatArray

if TYPE_CHECKING:
    import pandas as pd


class DivergenceError(RuntimeError):
    """A rollout left its stated bounds or became non-finite (``on_divergence="raise"``)."""

    def __init__(self, info: Divergence) -> None:
        super().__init__(info.message)
        self.info = info
        self.time = info.time
        self.joint = info.joint
        self.reason = info.reason


@dataclass(frozen=True)
class Divergence:
    time: float
    joint: int
    reason: str

    @property
    def message(self) -> str:
        return f"rollout diverged at t = {self.time:.6g} s on joint {self.joint}: {self.reason}"


@dataclass(frozen=True)
class LimitEvent:
    """A joint outside the plant's joint limits during a run: the first time (s) it was, the
    deepest excursion beyond them (rad, m), and the fraction of the samples it spent there."""

    joint: int
    time: float
    depth: float
    fraction: float

    @property
    def message(self) -> str:
        return (f"joint {self.joint} left its limits at t = {self.time:.6g} s, by up to "
                f"{self.depth:.3g}, for {100 * self.fraction:.3g} % of the run")


def limit_events(sums: FloatArray, t: FloatArray, rows: int) -> tuple[LimitEvent, ...]:
    """The events of one rollout from the engine's sums (3, 3) per joint (first sample, depth,
    samples outside) over its ``rows`` recorded samples on the grid ``t``."""
    return tuple(LimitEvent(joint=j + 1, time=float(t[int(sums[j, 0])]),
                            depth=float(sums[j, 1]), fraction=float(sums[j, 2]) / rows)
                 for j in range(3) if sums[j, 2] > 0)


def limit_sums(q: FloatArray, q_min: Any, q_max: Any) -> FloatArray:
    """The engine's joint-limit sums (3, 3) of a recorded trajectory q (N, 3): per joint the
    first sample outside [q_min, q_max] (−1: none), the deepest excursion, the samples outside
    (the engine's own arithmetic, :func:`cyltrack.metrics.limit_excursion`)."""
    from cyltrack.metrics import limit_excursion

    d = limit_excursion(q, q_min, q_max)
    out = d > 0.0
    return np.stack([np.where(out.any(axis=0), out.argmax(axis=0), -1),
                     np.max(d, axis=0, initial=0.0), out.sum(axis=0)], axis=1).astype(float)


def limit_columns(events: FloatArray, t: FloatArray, rows: Any) -> dict[str, FloatArray]:
    """The per rollout × joint columns of a frame from the sums (N, 3, 3) of N rollouts of
    ``rows`` (N,) recorded samples each on the grid t: limit_time (first time outside the joint
    limits, NaN: never), limit_depth, limit_fraction (of the samples)."""
    first = events[:, :, 0].astype(np.int64)
    return {"limit_time": np.where(first >= 0, t[np.maximum(first, 0)], np.nan).ravel(),
            "limit_depth": events[:, :, 1].ravel(),
            "limit_fraction": (events[:, :, 2] / np.reshape(rows, (-1, 1))).ravel()}


@dataclass(frozen=True)
class Result:
    t: FloatArray
    q: FloatArray
    qd: FloatArray
    q_d: FloatArray
    qd_d: FloatArray
    qdd_d: FloatArray
    tau: FloatArray
    tau_cmd: FloatArray
    d: FloatArray
    diag: dict[str, FloatArray]
    divergence: Divergence | None
    config: dict[str, Any] = field(default_factory=dict)
    #: how to compute Δ after the run (plant, model, λ, printed) — see :attr:`delta`
    delta_inputs: tuple[FloatArray, FloatArray, FloatArray, bool] | None = field(
        default=None, repr=False, compare=False)
    #: the engine's joint-limit sums (3, 3): per joint first sample outside, deepest excursion,
    #: samples outside (None: from ``q`` and the config's joint limits)
    limit_sums: FloatArray | None = field(default=None, repr=False, compare=False)

    @property
    def limit_events(self) -> tuple[LimitEvent, ...]:
        """Each joint that left the plant's joint limits (:class:`LimitEvent`), over the run."""
        sums = self.limit_sums
        if sums is None:
            lim = self.config.get("joint_limits")
            if lim is None:
                return ()
            sums = limit_sums(self.q, lim["q_min"], lim["q_max"])
        return limit_events(sums, self.t, self.t.shape[0])

    @functools.cached_property
    def delta(self) -> FloatArray | None:
        """The true lumped uncertainty Δ (N, 3) for the sliding-mode laws, None for the others;
        computed on first use (cyltrack.sim.uncertainty), not with every run."""
        if self.delta_inputs is None:
            return None
        from cyltrack.sim.uncertainty import lumped_uncertainty

        plant, model, lam, printed = self.delta_inputs
        return lumped_uncertainty(plant, model, lam, printed, self.q, self.qd, self.q_d,
                                  self.qd_d, self.qdd_d, self.d)

    @property
    def e(self) -> FloatArray:
        return self.q_d - self.q

    @property
    def diverged(self) -> bool:
        return self.divergence is not None

    def metrics(self, window: tuple[float, float] | None = None, **kwargs: Any
                ) -> dict[str, FloatArray]:
        """Per-joint metrics (:func:`cyltrack.metrics.summary`) over ``window`` (s). A run with
        fewer than two samples (one that diverged at t = 0) has none: ``ValueError``."""
        from cyltrack import metrics

        if self.t.shape[0] < 2:
            why = ("" if self.divergence is None
                   else f" (it diverged: {self.divergence.message})")
            raise ValueError(f"metrics: the run has {self.t.shape[0]} sample(s){why}; metrics "
                             f"need at least 2")
        if window is not None:
            if isinstance(window, str | bytes) or np.ndim(window) != 1 or len(window) != 2:
                raise v.ArgumentTypeError(f"window: expected (t0, t1) in s or None, got "
                                          f"{window!r}")
            window = (v.finite("window[0]", window[0]), v.finite("window[1]", window[1]))

        tau_max = kwargs.pop("tau_max", self.config.get("saturation"))
        lim = self.config.get("joint_limits") or {}
        kwargs.setdefault("q_min", lim.get("q_min"))
        kwargs.setdefault("q_max", lim.get("q_max"))
        return metrics.summary(self.t, self.e, self.tau, q=self.q, q_d=self.q_d,
                               q0=self.q[0], tau_max=tau_max, window=window, **kwargs)

    def to_frame(self) -> pd.DataFrame:
        """One row per sample; columns t, then q, qd, q_d, qd_d, qdd_d, e, tau, tau_cmd, d for
        joints 1-3, the law's diagnostics, and delta1..delta3 where Δ is known."""
        import pandas as pd

        cols: dict[str, FloatArray] = {"t": self.t}
        for name in ("q", "qd", "q_d", "qd_d", "qdd_d", "e", "tau", "tau_cmd", "d"):
            arr = getattr(self, name)
            for j in range(3):
                cols[f"{name}{j + 1}"] = arr[:, j]
        cols.update(self.diag)
        if self.delta is not None:
            for j in range(3):
                cols[f"delta{j + 1}"] = self.delta[:, j]
        return pd.DataFrame(cols)

    def save(self, directory: str | Path, *, fmt: str = "csv") -> Path:
        """Write the signals (``result.csv`` or ``result.parquet``) and ``config.json`` (the full
        configuration, seed, package version, divergence) into ``directory``."""
        if fmt not in ("csv", "parquet"):
            raise ValueError(f"fmt: must be 'csv' or 'parquet', got {fmt!r}")
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        frame = self.to_frame()
        if fmt == "csv":
            frame.to_csv(out / "result.csv", index=False)
        else:
            frame.to_parquet(out / "result.parquet", index=False)
        meta = dict(self.config)
        meta["divergence"] = (None if self.divergence is None else
                              {"time": self.divergence.time, "joint": self.divergence.joint,
                               "reason": self.divergence.reason})
        meta["limit_events"] = [dataclasses.asdict(ev) for ev in self.limit_events]
        (out / "config.json").write_text(json.dumps(meta, indent=2, default=_jsonable))
        return out

    def plot(self, **kwargs: Any) -> Any:
        """Responses, errors and torques per joint (matplotlib figure); see cyltrack.report."""
        from cyltrack.report.figures import plot_result

        return plot_result(self, **kwargs)

    def _repr_html_(self) -> str:
        """Jupyter's display: the configuration and metrics (:mod:`cyltrack.report.notebook`)."""
        from cyltrack.report.notebook import result_html

        return result_html(self)


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, tuple):
        return list(x)
    return str(x)


@dataclass(frozen=True)
class BatchResult:
    """What :func:`cyltrack.simulate_batch` returns: per-rollout metrics and divergences, the
    draws that made each rollout, and (``save="trajectory"`` or ``"both"``) the trajectories.

    ===================  ===============  =======================================================
    field                shape            meaning
    ===================  ===============  =======================================================
    metrics              (N, 9, 3)|None   :data:`~cyltrack.sim.engine.BATCH_METRICS` per rollout
                                          and joint over t ≥ window_start (NaN if it diverged)
    status               (N, 4)           rows recorded, diverged (0/1), joint (1-3), reason code
    divergence_time      (N,)             s; NaN where the rollout did not diverge
    divergence_reason    N strings        "" where it did not
    plants, seeds        N each           each rollout's plant and seed
    disturbance_scale    (N, 3)           each rollout's per-joint multiplier on the disturbance
    t, q_d               (n+1,), (n+1,3)  the grid and the shared reference
    events               (N, 3, 3)        per rollout and joint: first sample outside the joint
                                          limits (−1: none), deepest excursion, samples outside
    trajectories         dict|None        q, qd, tau, tau_cmd: (N, n+1, 3) each (rows past a
                                          divergence are not valid: see :meth:`result`)
    diag                 dict|None        the law's diag, name → (N, n+1)
    ===================  ===============  =======================================================
    """

    metrics: FloatArray | None
    status: Any
    divergence_time: FloatArray
    divergence_reason: tuple[str, ...]
    plants: tuple[Any, ...]
    seeds: tuple[int | None, ...]
    disturbance_scale: FloatArray
    window_start: float
    config: dict[str, Any]
    t: FloatArray
    q_d: FloatArray
    trajectories: dict[str, FloatArray] | None = None
    diag: dict[str, FloatArray] | None = None
    events: FloatArray | None = None
    #: each rollout's row of the engine's ``limits`` (saturation, bounds, joint limits, stops)
    limits: FloatArray | None = field(default=None, repr=False)

    def limit_events(self, i: int) -> tuple[LimitEvent, ...]:
        """Rollout i's joint-limit events (:class:`LimitEvent`)."""
        if self.events is None:
            return ()
        return limit_events(self.events[i], self.t, int(self.status[i, 0]))

    def __len__(self) -> int:
        return int(self.status.shape[0])

    @property
    def diverged(self) -> Any:
        """(N,) bool: which rollouts diverged."""
        return self.status[:, 1].astype(bool)

    @property
    def divergences(self) -> list[tuple[int, Divergence]]:
        """(rollout, :class:`Divergence`) of every rollout that diverged."""
        return [(int(i), Divergence(time=float(self.divergence_time[i]),
                                    joint=int(self.status[i, 2]),
                                    reason=self.divergence_reason[i]))
                for i in np.flatnonzero(self.diverged)]

    def draws(self) -> pd.DataFrame:
        """One row per rollout: its seed, disturbance scale and plant parameters."""
        import pandas as pd

        rows = []
        for i, (plant, seed) in enumerate(zip(self.plants, self.seeds, strict=True)):
            p = plant.params
            row: dict[str, Any] = {"rollout": i, "seed": seed}
            for j in range(3):
                row[f"dist_scale_{j + 1}"] = float(self.disturbance_scale[i, j])
            for name in ("m1", "m2", "m3", "I3", "payload"):
                row[name] = float(getattr(p, name))
            for name in ("viscous", "coulomb"):
                for j in range(3):
                    row[f"{name}_{j + 1}"] = float(getattr(p, name)[j])
            rows.append(row)
        return pd.DataFrame(rows)

    def to_frame(self) -> pd.DataFrame:
        """One row per rollout × joint: rollout, joint, the metrics, diverged, divergence_time,
        divergence_joint, divergence_reason, and the joint's limit events: limit_time (first
        time outside its limits, NaN: never), limit_depth, limit_fraction (of the samples)."""
        import pandas as pd

        from cyltrack.sim.engine import BATCH_METRICS

        N = len(self)
        rows: dict[str, Any] = {"rollout": np.repeat(np.arange(N), 3),
                                "joint": np.tile(np.arange(1, 4), N)}
        if self.metrics is not None:
            for k, name in enumerate(BATCH_METRICS):
                rows[name] = self.metrics[:, k, :].ravel()
        div = self.diverged
        rows["diverged"] = np.repeat(div, 3)
        rows["divergence_time"] = np.repeat(self.divergence_time, 3)
        rows["divergence_joint"] = np.repeat(np.where(div, self.status[:, 2], 0), 3)
        rows["divergence_reason"] = np.repeat(list(self.divergence_reason), 3)
        if self.events is not None:
            rows.update(limit_columns(self.events, self.t, self.status[:, 0]))
        return pd.DataFrame(rows)

    def result(self, i: int) -> Result:
        """Rollout i as a :class:`Result` (needs ``save="trajectory"`` or ``"both"``)."""
        if self.trajectories is None or self.diag is None:
            raise ValueError("result: the batch kept no trajectories; run it with "
                             "save='trajectory' or save='both'")
        i = v.integer("i", i)
        if not 0 <= i < len(self):
            raise ValueError(f"result: rollout must lie in [0, {len(self)}), got {i}")
        rows = int(self.status[i, 0])
        s = slice(0, rows)
        tr = self.trajectories
        div = None
        if self.status[i, 1]:
            div = Divergence(time=float(self.divergence_time[i]), joint=int(self.status[i, 2]),
                             reason=self.divergence_reason[i])
        nan = np.full((rows, 3), np.nan)  # q̇_d, q̈_d, d are not kept per rollout
        return Result(t=self.t[s], q=tr["q"][i, s], qd=tr["qd"][i, s], q_d=self.q_d[s],
                      qd_d=nan, qdd_d=nan, tau=tr["tau"][i, s], tau_cmd=tr["tau_cmd"][i, s],
                      d=nan, diag={k: v[i, s] for k, v in self.diag.items()}, divergence=div,
                      config={**self.config, **self._limits_config(i), "seed": self.seeds[i],
                              "plant": repr(self.plants[i].params)},
                      limit_sums=None if self.events is None else self.events[i])

    def _limits_config(self, i: int) -> dict[str, Any]:
        # rollout i's own saturation and joint limits, as its single rollout's config has them
        if self.limits is None:
            return {}
        from cyltrack.sim.engine import LIM_JHI, LIM_JLO, LIM_TAU

        row = self.limits[i]
        sat = row[LIM_TAU:LIM_TAU + 3]
        return {"saturation": sat.tolist() if np.all(np.isfinite(sat)) else None,
                "joint_limits": {"q_min": row[LIM_JLO:LIM_JLO + 3].tolist(),
                                 "q_max": row[LIM_JHI:LIM_JHI + 3].tolist()}}

    def plot(self, metric: str = "rmse", **kwargs: Any) -> Any:
        """The distribution of ``metric`` per joint over the rollouts that did not diverge
        (matplotlib figure); see cyltrack.report.figures."""
        from cyltrack.report.figures import plot_batch

        return plot_batch(self, metric, **kwargs)

    def _repr_html_(self) -> str:
        """Jupyter's display: the configuration, divergences and metric quantiles
        (:mod:`cyltrack.report.notebook`)."""
        from cyltrack.report.notebook import batch_html

        return batch_html(self)
