"""A Gymnasium environment of the arm over cyltrack's scenarios, and the evaluation of a policy
into the same per-rollout frame a sweep gives (install the extra: ``pip install cyltrack[gym]``).

    env = cyltrack.gym.TrackingEnv("physical/sinusoid")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(action)

An episode is one run of the scenario: its reference, duration, control period, substeps,
disturbance, measurement noise and divergence bounds, on a plant drawn from its uncertainty
(the scenario's ``[vary]`` table, or ``mass=0.2,inertia=0.2``; ``randomize=False``: the
scenario's own plant). The plant is integrated by the simulator's own RK4 step
(:func:`cyltrack.sim.engine.rk4_step`) with the torque held over the period, so a policy that
computes what a law computes gives what :func:`cyltrack.simulate` gives, to the rounding of the
action's scaling.

=============  ==========  ========================================================================
space          shape       meaning
=============  ==========  ========================================================================
action         (3,)        torque as a fraction of the plant's actuator limits ``tau_max``, in
                           [−1, 1] (clipped): τ_j = a_j · tau_max_j
observation    (21,)       e = q_d − q̃, ė = q̇_d − q̃̇ (3 each), the measured q̃, q̃̇ (with the
                           scenario's noise), and q_d, q̇_d, q̈_d at the current sample
=============  ==========  ========================================================================

Reward per period (a choice, stated: the league table never uses it, :func:`evaluate` scores a
policy by the same metrics as the laws): r = −Σ_j (e_j / σ_j)² − c Σ_j a_j² on the true error
after the period, σ = (1 mrad, 1 mm, 1 mm), c = 0.01. ``terminated`` when the state leaves the
run's divergence bounds or stops being finite (``info["divergence"]`` names the joint and the
reason), ``truncated`` at the scenario's duration.

:func:`evaluate` runs a policy (``obs -> action``) on the draws 0 … n − 1 that
``cyltrack.sweep.run(scenario, n, seed=seed)`` uses for every controller (common random
numbers), and returns the sweep's per-rollout frame (``controller, rollout, joint``, the batch
metrics over the scenario's window by the engine's own accumulator, divergence columns, the
draws), so the policy's rows stand beside the ten laws' in one table.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as exc:  # pragma: no cover - the extra is not installed
    raise ImportError("cyltrack.gym needs gymnasium: pip install 'cyltrack[gym]'") from exc
import numpy as np

from cyltrack.sim.engine import (
    BATCH_METRICS,
    REASONS,
    rk4_step,
    rk4_step_stops,
    trajectory_metrics,
)
from cyltrack.sim.result import limit_columns, limit_sums
from cyltrack.sim.simulate import prepare
from cyltrack.sweep import montecarlo as mc

if TYPE_CHECKING:
    import pandas as pd

#: reward scales: σ (rad, m, m) of the error term and c of the effort term
SIGMA = (1e-3, 1e-3, 1e-3)
EFFORT = 0.01
OBS_SIZE = 21


class TrackingEnv(gymnasium.Env):
    """One scenario as a Gymnasium environment (see the module docstring)."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, scenario: Any = "physical/sinusoid", *, randomize: bool = True,
                 vary: str | Mapping[str, Any] | None = None) -> None:
        self.scenario = mc.resolve_scenario(scenario)
        self.randomize = bool(randomize)
        self.vary_spec = mc.resolve_spec(self.scenario, vary)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float64)
        self.observation_space = spaces.Box(-self._obs_bound(), self._obs_bound(),
                                            dtype=np.float64)
        self._obs = np.zeros(OBS_SIZE)
        self._episode: dict[str, Any] | None = None

    def _obs_bound(self) -> np.ndarray:
        """Finite bounds of the observation: twice what a run inside its divergence bounds can
        show (the reference's largest values, the state's bounds, 10 σ of measurement noise)."""
        sc = self.scenario
        kw = dict(sc.run_kwargs())
        kw.pop("nominal", None)
        prep = prepare(sc.plant, None, sc.reference, sc.duration, **kw)
        rq, rqd, rqdd = (np.max(np.abs(a), axis=0) for a in (prep.Qd, prep.Qdd, prep.Qddd))
        nq = np.zeros(3) if prep.Nq.shape[0] == 0 else 10.0 * np.std(prep.Nq, axis=0)
        nqd = np.zeros(3) if prep.Nqd.shape[0] == 0 else 10.0 * np.std(prep.Nqd, axis=0)
        for key in ("noise_q", "noise_qd"):
            lvl = getattr(self.vary_spec, key)
            if lvl is not None:
                (nq if key == "noise_q" else nqd)[:] = np.maximum(
                    nq if key == "noise_q" else nqd, 10.0 * lvl)
        b = prep.bounds  # q_lo, q_hi, |q̇| max, |τ| max
        bq = np.maximum(np.abs(b[0:3]), np.abs(b[3:6])) + nq
        bqd = b[6:9] + nqd
        return 2.0 * np.concatenate([rq + bq, rqd + bqd, bq, bqd, rq, rqd, rqdd]) + 1.0

    # -- an episode ---------------------------------------------------------------------------
    def _start(self, d: mc.Draw | None, sim_seed: int | None) -> None:
        sc = self.scenario
        kw = dict(sc.run_kwargs())
        kw.pop("nominal", None)  # no law: no nominal model
        kw["seed"] = sim_seed if sim_seed is not None else kw.get("seed")
        plant = sc.plant
        if d is not None:
            plant = d.plant
            kw["disturbance_scale"] = np.full(3, d.dist_scale)
            spec = self.vary_spec
            if spec.noise_q is not None or spec.noise_qd is not None:
                from cyltrack.sim.disturbance import MeasurementNoise

                kw["noise"] = MeasurementNoise(q_std=(spec.noise_q or 0.0,) * 3,
                                               qd_std=(spec.noise_qd or 0.0,) * 3)
            if d.onset is not None and kw.get("disturbance") is not None:
                kw["disturbance"] = mc._shift_onset(kw["disturbance"], d.onset)
        prep = prepare(plant, None, sc.reference, sc.duration, **kw)
        n1 = prep.t.shape[0]
        p = plant.pack()
        self._episode = {
            "prep": prep, "plant": plant, "p": p, "k": 0, "n": n1 - 1,
            # the plant's end stops as the engine takes them (None: none)
            "stops": None if not plant.params.has_end_stops else tuple(
                tuple(float(x) for x in getattr(plant.params, f)) for f in
                ("q_min", "q_max", "stop_stiffness", "stop_damping")),
            "coulomb": bool(np.any(np.asarray(plant.params.coulomb) != 0.0)),
            "tau_max": np.asarray(plant.params.tau_max, dtype=np.float64),
            "x": np.concatenate([prep.q0, prep.qd0]).astype(np.float64),
            "q": np.full((n1, 3), np.nan), "tau": np.full((n1, 3), np.nan),
            "divergence": None, "draw": d,
        }
        self._episode["q"][0] = prep.q0

    def _observe(self) -> np.ndarray:
        ep = self._episode
        assert ep is not None
        prep, k, x = ep["prep"], ep["k"], ep["x"]
        q, qd = x[:3].copy(), x[3:].copy()
        if prep.Nq.shape[0]:
            q += prep.Nq[k]
            qd += prep.Nqd[k]
        o = self._obs
        o[0:3] = prep.Qd[k] - q
        o[3:6] = prep.Qdd[k] - qd
        o[6:9], o[9:12] = q, qd
        o[12:15], o[15:18], o[18:21] = prep.Qd[k], prep.Qdd[k], prep.Qddd[k]
        return o.copy()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """A new episode; ``seed`` makes the draw (and the run's noise) reproducible.
        ``options={"draw": (root_seed, index)}`` runs the sweep's draw ``index``."""
        super().reset(seed=seed)
        opts = options or {}
        if "draw" in opts:
            root, index = opts["draw"]
            d = mc.draw(self.vary_spec, self.scenario.plant, int(root), int(index),
                        self.scenario.dt_control)
            self._start(d, d.sim_seed)
        elif self.randomize:
            root = int(self.np_random.integers(0, 2**62))
            d = mc.draw(self.vary_spec, self.scenario.plant, root, 0,
                        self.scenario.dt_control)
            self._start(d, d.sim_seed)
        else:
            self._start(None, None)
        return self._observe(), self._info()

    def _info(self) -> dict[str, Any]:
        ep = self._episode
        assert ep is not None
        return {"t": float(ep["prep"].t[ep["k"]]), "divergence": ep["divergence"],
                "plant": ep["plant"]}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        ep = self._episode
        if ep is None:
            raise RuntimeError("step: call reset() first")
        if ep["divergence"] is not None or ep["k"] >= ep["n"]:
            raise RuntimeError("step: the episode has ended; call reset()")
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(3), -1.0, 1.0)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action: must be finite, got {action!r}")
        prep, k, x = ep["prep"], ep["k"], ep["x"]
        tau = a * ep["tau_max"]
        u = tau + prep.D[k]
        h = prep.dt / prep.substeps
        p = ep["p"]
        stops = ep["stops"]
        for _ in range(prep.substeps):
            if stops is None:
                x[:] = rk4_step(p, x[0], x[1], x[2], x[3], x[4], x[5], u[0], u[1], u[2], h,
                                ep["coulomb"])
            else:
                x[:] = rk4_step_stops(p, x[0], x[1], x[2], x[3], x[4], x[5], u[0], u[1], u[2],
                                      h, ep["coulomb"], stops)
        ep["tau"][k] = tau
        ep["k"] = k = k + 1
        ep["q"][k] = x[:3]
        b = prep.bounds
        bad = None
        for j in range(3):
            if not (math.isfinite(x[j]) and math.isfinite(x[3 + j])):
                bad = (j + 1, REASONS[1])
                break
            if not b[j] <= x[j] <= b[3 + j]:
                bad = (j + 1, REASONS[2])
                break
            if abs(x[3 + j]) > b[6 + j]:
                bad = (j + 1, REASONS[3])
                break
        if bad is not None:
            ep["divergence"] = {"time": float(prep.t[k]), "joint": bad[0], "reason": bad[1]}
            return self._obs.copy(), -math.inf, True, False, self._info()
        e = prep.Qd[k] - x[:3]
        reward = -float(np.sum((e / np.asarray(SIGMA)) ** 2) + EFFORT * np.sum(a * a))
        truncated = k >= ep["n"]
        if truncated:
            ep["tau"][k] = tau  # the last sample holds the last torque, as the simulator's
        return self._observe(), reward, False, truncated, self._info()

    def episode_metrics(self, window_start: float = 0.0) -> np.ndarray:
        """The batch metrics (9, 3) of the finished episode (NaN if it diverged), by the
        engine's accumulator over t ≥ ``window_start``."""
        ep = self._episode
        if ep is None or ep["divergence"] is not None or ep["k"] < ep["n"]:
            return np.full((len(BATCH_METRICS), 3), np.nan)
        prep = ep["prep"]
        out = np.empty((len(BATCH_METRICS), 3))
        trajectory_metrics(prep.dt, int(round(window_start / prep.dt)), ep["q"], prep.Qd,
                           ep["tau"], out)
        return out


    def episode_limit_columns(self) -> dict[str, np.ndarray]:
        """The episode's joint-limit events as a sweep frame's columns (limit_time,
        limit_depth, limit_fraction per joint) over its recorded samples."""
        ep = self._episode
        if ep is None:
            raise RuntimeError("episode_limit_columns: call reset() first")
        rows = ep["k"] + (0 if ep["divergence"] is not None else 1)
        p = ep["plant"].params
        sums = limit_sums(ep["q"][:rows], p.q_min, p.q_max)
        return limit_columns(sums[None], ep["prep"].t, np.array([rows]))


def evaluate(policy: Callable[[np.ndarray], Any], scenario: Any, n: int = 30, *,
             seed: int = 0, vary: str | Mapping[str, Any] | None = None,
             name: str = "policy") -> pd.DataFrame:
    """``policy`` on the sweep's draws 0 … n − 1 for root ``seed``: the sweep's per-rollout
    frame (one row per rollout × joint), its controller column ``name``."""
    import pandas as pd

    env = TrackingEnv(scenario, vary=vary)
    sc = env.scenario
    n = mc._positive_int("n", n)
    w0 = mc.window_start(sc, sc.duration)
    frames = []
    for i in range(n):
        obs, info = env.reset(options={"draw": (seed, i)})
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy(obs))
            done = terminated or truncated
        m = env.episode_metrics(w0)
        div = info["divergence"]
        d = env._episode["draw"] if env._episode is not None else None
        rows: dict[str, Any] = {"controller": name, "rollout": i, "joint": [1, 2, 3]}
        for k, metric in enumerate(BATCH_METRICS):
            rows[metric] = m[k]
        rows["diverged"] = div is not None
        rows["divergence_time"] = math.nan if div is None else div["time"]
        rows["divergence_joint"] = 0 if div is None else div["joint"]
        rows["divergence_reason"] = "" if div is None else div["reason"]
        rows.update(env.episode_limit_columns())
        frame = pd.DataFrame(rows)
        if d is not None:
            for col, val in d.row().items():
                frame[col] = val
            frame["sim_seed"] = np.uint64(d.sim_seed)
        frames.append(frame)
    return pd.concat(frames, ignore_index=True)
