"""Gain tuning: constrained Optuna studies over a law's gains, scored in SI units over the
scenario's metrics window and judged on plants the study never saw.

Search space (``SEARCH_SPACES``). For each listed gain field and each joint j, a parameter
``<field>_<j>`` drawn log-uniformly on [g₀/f, g₀·f] around the law's default g₀ (or the
scenario's ``[gains.<law>]`` override; f = 5 for the sliding-surface slope λ, which also sets
the error bandwidth; f = 10 for the others). Fields not listed (boundary layers, network layout,
limits) keep their defaults or the scenario's overrides.

Objective (``objective``). Each trial runs the same ``mc`` *tuning plants* (common random
numbers: rollout i of root ``seed``, drawn by :func:`cyltrack.sweep.montecarlo.draw` from the
``vary`` spec) and scores the mean over them of a windowed tracking error, in SI units, the same
for every law (nothing is normalised by a law's own defaults, so values of different laws
compare):

    J = (1/N) Σᵢ eᵢ,   eᵢ = RMS over the window of ‖p(qᵢ(t)) − p(q_d(t))‖  (``tip_rmse``, m)

with p the tool-tip position (:func:`cyltrack.model.kinematics.forward_kinematics`), so a θ1
error counts as the arc it moves the tip through. ``rmse``, ``iae``, ``ise`` and ``itae`` are
the per-joint metrics of :mod:`cyltrack.metrics` over the window summed over the joints (rad and
m added: a radian counts as a metre at 1 m reach). The window is the scenario's
``metrics_window`` (clipped to the run; the whole run if it has none), as ``Scenario.metrics``
uses it. A diverged rollout counts ``divergence_value`` (1.0, a tip error beyond the arm's
reach); it only orders trials that break the divergence constraint among themselves.

The batch engine's per-rollout metrics start at one ``window_start`` and run to the end, and the
torque constraints below need the whole run; so each trial saves the trajectories
(``simulate_batch(save="trajectory")``) and computes both from them, in chunks of at most
``max_bytes`` of trajectory.

Constraints (:class:`Constraints`; a trial is *feasible* when all hold on every tuning plant):

- peak torque: max |τ_cmd,j(t)| ≤ τ_max,j for t ≥ T_peak (the commanded torque: what the law
  asks of the actuator). Default τ_max: the scenario plant's ``ArmParameters.tau_max``, or no
  bound where the scenario's ``[tuning]`` table says ``actuator_limits = false`` (the paper's
  scenarios, which have no actuators). T_peak (``peak_from``, ``--peak-from``, the scenario's
  ``[tuning] peak_from``; default 0: the whole run). Why a start: an arm that starts at rest on
  a moving reference (the physical scenarios) begins with an error no actuator can remove at
  once, and every law's first command answers it. On physical/mismatch the peak is always at
  t = 0 (SMC's defaults command 1747 N·m on θ1 there, 17× the limit), so under the literal bound
  only two of ten laws have a feasible set, and the bound says nothing about tracking. From
  T_peak on the bound holds; before it the command is clipped by the scenario's saturation
  where it has one, as a real drive would clip it.
- chattering: the total variation of the applied τ_j per second over the run (the
  ``chattering`` metric) ≤ TV_max,j. Default TV_max,j = 2π f_b τ_max,j with f_b = 50 Hz
  (``DEFAULT_BANDWIDTH``). Why: by Bernstein's inequality a torque bounded by τ_max whose
  spectrum lies below f_b has |τ̇| ≤ 2π f_b τ_max, so its total variation per second is at most
  that; a law above the bound commands torque content the actuator cannot be assumed to pass.
  Why 50 Hz: the rigid-body model has no dynamics above the loop's own bandwidth, and a sampled
  loop is designed for a closed-loop bandwidth of about a twentieth of its sampling rate
  (G. F. Franklin, J. D. Powell, M. L. Workman, *Digital Control of Dynamic Systems*, 3rd ed.,
  1998, ch. 11), 50 Hz at the scenarios' 1 ms period; torque chattering above it is what excites
  the unmodelled drive and structure dynamics (K. D. Young, V. I. Utkin, Ü. Özgüner, "A control
  engineer's guide to sliding mode control", IEEE Trans. Control Syst. Technol. 7(3), 1999).
  It is a stated choice, not a measured drive: give ``bandwidth`` or ``tv_max`` for a real one.
- no rollout diverges (the engine's divergence checks).
- joint limits: q_min ≤ q ≤ q_max of the scenario plant, checked here on the saved trajectory
  (off where the scenario's ``[tuning]`` says ``joint_limits = false``).
  TODO(joint limits): when the engine reports joint-limit violations itself, read them from the
  batch result instead (the ``excess`` output of :func:`rollout_stats` is the one place).

Optuna's constrained TPE (``TPESampler(constraints_func=...)``, multivariate; values c ≤ 0 are
*feasible*) ranks infeasible trials by their total violation. The values are dimensionless:
max over plants of peak/τ_max − 1 and chattering/TV_max − 1 per joint, the number of diverged
rollouts, and the largest joint-limit excursion over the joint's range.

The defaults' check. When a study is created the base gains (the law's defaults with the
scenario's overrides) are scored on the same tuning plants with the same objective and
constraints. :func:`study_result` says ``defaults_better`` when they are feasible and score no
worse than the best feasible trial (or no trial is feasible).

Seeds and held-out plants. ``replicate`` k makes independent studies (their own sampler
streams) on the same tuning plants, so their results compare; :func:`tune_seeds` runs several
and reports the spread. Gains are judged on *held-out plants*: the draws of root
:func:`holdout_seed` (``seed``) — another seed stream, never used for tuning.

Determinism and resume. Trials run one at a time, and before each the TPE sampler is seeded
from (``seed``, ``replicate``, number of finished trials), so the same calls give the same trials
and a study interrupted between or during trials and resumed gives the trials an uninterrupted
one would (TPE sees only finished trials; ``constant_liar`` is off). Storage defaults to
``sqlite:///<out>/tune.db`` (opened with ``synchronous=OFF``: :func:`_storage` says why); the
study is named ``<scenario>:<controller>`` (``:r<k>`` for replicate k > 0); a stored study made
with other settings is refused.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from cyltrack import control, validation
from cyltrack.sweep import montecarlo as mc_mod
from cyltrack.sweep.spec import VarySpec

if TYPE_CHECKING:
    import optuna
    import pandas as pd

    from cyltrack.stats import PairedRatio

#: law → the gain fields tuned (per joint, log-uniform around the default)
SEARCH_SPACES: dict[str, tuple[str, ...]] = {
    "asmc-nn": ("lam", "k", "kd", "gamma"),
    "asmc-nn-paper": ("lam", "k", "gamma"),
    "smc": ("lam", "k", "kd"),
    "smc-paper": ("lam", "k"),
    "fsmc": ("lam", "kd", "k"),
    "pid": ("kp", "ki", "kd"),
    "ctc": ("kp", "kv"),
    "stsmc": ("lam", "kd", "k1", "k2"),
    "asmc-gain": ("lam", "kd", "gamma", "k0"),
    "pd-gravity": ("kp", "kd"),
}
#: half-width factor f of the log-uniform range [g₀/f, g₀·f], per field (default 10)
SPREAD: dict[str, float] = {"lam": 5.0}
#: the tracking metrics a study can minimise (module docstring)
OBJECTIVES = ("tip_rmse", "rmse", "iae", "ise", "itae")
#: f_b, Hz: the default chattering bound is 2π f_b τ_max per joint (module docstring)
DEFAULT_BANDWIDTH = 50.0
#: a diverged rollout's error in the objective's unit (beyond the arm's reach for tip_rmse)
DIVERGENCE_VALUE = 1.0
#: trajectory memory per simulate_batch call of an evaluation, bytes
MAX_BYTES = 2 << 30
#: the constraint values' names, in order (Optuna's constraint keys)
CONSTRAINT_NAMES = ("peak_1", "peak_2", "peak_3", "chattering_1", "chattering_2",
                    "chattering_3", "diverged", "joint_limits")
#: constraint values are capped here (Optuna needs finite numbers)
_CAP = 1e12
#: tags the held-out seed stream (ASCII "HOLDOUT")
_HOLDOUT_TAG = 0x484F4C444F5554


# -- search space ---------------------------------------------------------------------------------
def tuned_fields(controller: str) -> tuple[str, ...]:
    """The gain fields tuned for ``controller``: :data:`SEARCH_SPACES` for cyltrack's laws, the
    class's ``tuned`` for a law of your own (a ``module:Class`` name, a registered name or an
    entry point; :attr:`cyltrack.control.base.Controller.tuned`)."""
    if controller in SEARCH_SPACES:
        return SEARCH_SPACES[controller]
    cls = control.resolve(controller)
    declared = tuple(getattr(cls, "tuned", ()))
    if not declared:
        raise ValueError(f"controller: no search space for {controller!r}: declare the gain "
                         f"fields to tune on its class, e.g. tuned = ('kp', 'kd'); cyltrack's "
                         f"own: {list(SEARCH_SPACES)}")
    names = {f.name for f in fields(cls.gains_type)}
    unknown = [f for f in declared if f not in names]
    if unknown:
        raise ValueError(f"controller: {controller!r} declares tuned = {declared}, but "
                         f"{unknown} are not fields of {cls.gains_type.__name__}; its fields: "
                         f"{sorted(names)}")
    return declared


def search_space(controller: str,
                 base: Mapping[str, Any] | None = None) -> dict[str, tuple[float, float]]:
    """``{"<field>_<j>": (low, high)}`` for ``controller`` around ``base`` gains (default: the
    law's defaults) over :func:`tuned_fields`. A default of 0 cannot anchor a log range and is
    left out."""
    tuned = tuned_fields(controller)
    gains = control.make(controller, **dict(base or {})).gains
    out: dict[str, tuple[float, float]] = {}
    for name in tuned:
        g0 = getattr(gains, name)
        f = SPREAD.get(name, 10.0)
        for j, x in enumerate(g0 if isinstance(g0, tuple) else (g0,)):
            if x > 0:
                key = f"{name}_{j + 1}" if isinstance(g0, tuple) else name
                out[key] = (x / f, x * f)
    return out


def gains_from_params(controller: str, params: Mapping[str, float],
                      base: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Trial parameters → a gain override dict (per-joint fields as 3-tuples)."""
    tuned = tuned_fields(controller)
    gains = control.make(controller, **dict(base or {})).gains
    out: dict[str, Any] = {}
    for f in fields(gains):
        if f.name not in tuned:
            continue
        cur = getattr(gains, f.name)
        if isinstance(cur, tuple):
            out[f.name] = tuple(float(params.get(f"{f.name}_{j + 1}", cur[j])) for j in range(3))
        else:
            out[f.name] = float(params.get(f.name, cur))
    return out


def _check_space(controller: str, space: Mapping[str, Sequence[float]],
                 base: Mapping[str, Any]) -> dict[str, tuple[float, float]]:
    known = search_space(controller, base)
    out: dict[str, tuple[float, float]] = {}
    for key, rng in space.items():
        if key not in known:
            raise ValueError(f"space: {key!r} is not a tuned parameter of {controller!r}; "
                             f"known: {list(known)}")
        lo, hi = (float(x) for x in rng)
        if not (0.0 < lo <= hi and math.isfinite(hi)):
            raise ValueError(f"space: {key}: needs 0 < low <= high < inf (a log range), got "
                             f"({lo}, {hi})")
        out[key] = (lo, hi)
    return out


def toml_snippet(controller: str, gains: Mapping[str, Any], comment: str = "") -> str:
    """A ``[gains.<controller>]`` table for a scenario file. Numbers are written with Python's
    shortest round-trip repr, so the table loads back to the very gains that were scored."""
    lines = [f"# {line}" for line in comment.splitlines()] if comment else []
    # a bare TOML key, or a quoted one (a name such as "asmc-nn" or "package.module:Class")
    bare = controller.replace("_", "").isalnum() and controller.isascii()
    lines.append(f"[gains.{controller}]" if bare else f"[gains.{json.dumps(controller)}]")
    for k, val in gains.items():
        if isinstance(val, tuple | list):
            lines.append(f"{k} = [{', '.join(repr(float(x)) for x in val)}]")
        else:
            lines.append(f"{k} = {float(val)!r}")
    return "\n".join(lines) + "\n"


# -- constraints ----------------------------------------------------------------------------------
def _triple(name: str, value: float | Sequence[float] | None) -> tuple[float, float, float] | None:
    if value is None:
        return None
    vals = [value] * 3 if isinstance(value, int | float) else list(value)
    if len(vals) != 3:
        raise ValueError(f"{name}: expected one number or one per joint (3), got {vals!r}")
    out = []
    for j, x in enumerate(vals):
        if isinstance(x, bool) or not isinstance(x, int | float) or math.isnan(x) or x <= 0:
            raise ValueError(f"{name}: joint {j + 1} must be a number > 0 (inf: no bound), "
                             f"got {x!r}")
        out.append(float(x))
    return (out[0], out[1], out[2])


@dataclass(frozen=True)
class Constraints:
    """What a feasible gain set must respect (module docstring). ``None`` takes the scenario's
    physics (its plant and its ``[tuning]`` table): ``tau_max`` the plant's actuator limits (no
    bound if the scenario has no actuators), ``tv_max`` 2π·``bandwidth``·τ_max, ``peak_from``
    the time from which the peak bound holds (s; the scenario's, default 0), ``joint_limits``
    the scenario's (default on); a number applies to every joint, ``inf`` removes a bound."""

    tau_max: float | Sequence[float] | None = None
    tv_max: float | Sequence[float] | None = None
    bandwidth: float = DEFAULT_BANDWIDTH
    divergence: bool = True
    joint_limits: bool | None = None
    peak_from: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "tau_max", _triple("tau_max", self.tau_max))
        object.__setattr__(self, "tv_max", _triple("tv_max", self.tv_max))
        b = self.bandwidth
        if isinstance(b, bool) or not isinstance(b, int | float) or not (0 < b < math.inf):
            raise ValueError(f"bandwidth: must be a finite number > 0 Hz, got {b!r}")
        object.__setattr__(self, "bandwidth", float(b))
        t = self.peak_from
        if t is not None:
            if isinstance(t, bool) or not isinstance(t, int | float) or not (0 <= t < math.inf):
                raise ValueError(f"peak_from: must be a finite number of seconds >= 0, got "
                                 f"{t!r}")
            object.__setattr__(self, "peak_from", float(t))

    def resolve(self, plant: Any, scenario: Any = None) -> Limits:
        """The bounds for ``plant`` (a CylindricalArm: its ``params.tau_max``, q_min, q_max)
        and ``scenario``'s ``[tuning]`` defaults (``tuning_actuator_limits``,
        ``tuning_joint_limits``, ``tuning_peak_from``; absent: on, on, 0)."""
        p = plant.params
        actuators = bool(getattr(scenario, "tuning_actuator_limits", True))
        tau = np.asarray(self.tau_max if self.tau_max is not None else
                         p.tau_max if actuators else (math.inf,) * 3, dtype=float)
        tv = (np.asarray(self.tv_max, dtype=float) if self.tv_max is not None
              else 2.0 * math.pi * self.bandwidth * tau)
        joints = (self.joint_limits if self.joint_limits is not None
                  else bool(getattr(scenario, "tuning_joint_limits", True)))
        t0 = (self.peak_from if self.peak_from is not None
              else float(getattr(scenario, "tuning_peak_from", 0.0)))
        # the scales the summaries and plots divide by: the bound, or where there is none the
        # plant's actuators (so a scenario without limits still has unit-free fronts)
        tau_ref = np.where(np.isfinite(tau), tau, np.asarray(p.tau_max, dtype=float))
        tv_ref = np.where(np.isfinite(tv), tv, 2.0 * math.pi * self.bandwidth * tau_ref)
        return Limits(tau_max=tuple(tau.tolist()), tv_max=tuple(tv.tolist()),
                      q_min=tuple(float(x) for x in p.q_min),
                      q_max=tuple(float(x) for x in p.q_max),
                      divergence=self.divergence, joint_limits=joints, peak_from=float(t0),
                      tau_ref=tuple(tau_ref.tolist()), tv_ref=tuple(tv_ref.tolist()))


@dataclass(frozen=True)
class Limits:
    """:class:`Constraints` resolved for one scenario: the numbers a trial is held to."""

    tau_max: tuple[float, ...]
    tv_max: tuple[float, ...]
    q_min: tuple[float, ...]
    q_max: tuple[float, ...]
    divergence: bool = True
    joint_limits: bool = True
    #: s: the peak bound holds for t >= peak_from (module docstring)
    peak_from: float = 0.0
    #: what the summaries' ratios divide by: the bounds, the plant's where a bound is inf
    tau_ref: tuple[float, ...] | None = None
    tv_ref: tuple[float, ...] | None = None

    def as_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


# -- plants and windows ---------------------------------------------------------------------------
def holdout_seed(seed: int) -> int:
    """The root seed of the held-out plants for tuning root ``seed``: a 128-bit number from
    ``SeedSequence((seed, tag))``, so no tuning root (a seed a person types) ever equals it."""
    words = np.random.SeedSequence((int(seed), _HOLDOUT_TAG)).generate_state(4, np.uint32)
    return int.from_bytes(words.astype("<u4").tobytes(), "little")


def draws(sc: Any, spec: VarySpec, root: int, n: int, dt: float = 1e-3) -> list[mc_mod.Draw]:
    """Rollouts 0 … n − 1 of root seed ``root`` (the sweep's draws)."""
    return [mc_mod.draw(spec, sc.plant, root, i, dt) for i in range(n)]


def objective_window(sc: Any, duration: float) -> tuple[float, float]:
    """(t0, t1) s: the scenario's metrics window clipped to a run of ``duration`` s (from t0 to
    the end if it ends later; the whole run if it has none or starts after the end)."""
    win = getattr(sc, "metrics_window", None)
    if win is None or win[0] >= duration:
        return (0.0, float(duration))
    return (float(win[0]), float(min(win[1], duration)))


# -- evaluation -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Evaluation:
    """One gain set on N plants: per rollout, what the objective and the constraints read.

    ``value`` (N,) the rollout's objective (NaN where it diverged); ``tip`` (N,) the windowed
    tip RMSE, m; ``error`` (N, 3) the windowed per-joint RMSE (rad, m, m); ``peak`` (N, 3)
    max |τ_cmd| from the limits' ``peak_from`` on; over the whole run: ``chattering`` (N, 3)
    the total variation of τ per second,
    ``energy`` (N, 3) ∫τ² dt, ``excess`` (N, 3) the largest excursion beyond the joint limits
    (0 inside); ``diverged`` (N,); ``duration`` s of the run.
    """

    objective: str
    value: np.ndarray
    tip: np.ndarray
    error: np.ndarray
    peak: np.ndarray
    chattering: np.ndarray
    energy: np.ndarray
    excess: np.ndarray
    diverged: np.ndarray
    duration: float

    def __len__(self) -> int:
        return int(self.value.shape[0])

    def score(self, divergence_value: float = DIVERGENCE_VALUE) -> float:
        """J: the mean objective, a diverged rollout counted as ``divergence_value``."""
        v = np.where(self.diverged | ~np.isfinite(self.value), divergence_value, self.value)
        return float(np.mean(v))

    def constraint_values(self, limits: Limits) -> list[float]:
        """The values of :data:`CONSTRAINT_NAMES` (≤ 0: satisfied on every plant)."""
        def worst(x: np.ndarray, bound: Sequence[float]) -> list[float]:
            r = np.where(np.isfinite(x), x, np.inf) / np.asarray(bound)
            r = np.where(np.isnan(r), 0.0, r)  # inf/inf: an unbounded joint
            return [float(min(_CAP, np.max(r[:, j]) - 1.0)) for j in range(3)]

        out = worst(self.peak, limits.tau_max) + worst(self.chattering, limits.tv_max)
        out.append(float(np.sum(self.diverged)) if limits.divergence else 0.0)
        if limits.joint_limits:
            span = np.asarray(limits.q_max) - np.asarray(limits.q_min)
            out.append(float(min(_CAP, np.max(self.excess / span))))
        else:
            out.append(0.0)
        return out

    def feasible(self, limits: Limits) -> bool:
        return all(c <= 0.0 for c in self.constraint_values(limits))

    def rollout_feasible(self, limits: Limits) -> np.ndarray:
        """(N,) bool: which rollouts respect every bound (and did not diverge)."""
        ok = ~self.diverged
        ok &= np.all(self.peak <= np.asarray(limits.tau_max), axis=1)
        ok &= np.all(self.chattering <= np.asarray(limits.tv_max), axis=1)
        if limits.joint_limits:
            ok &= np.all(self.excess <= 0.0, axis=1)
        return np.asarray(ok)

    def summary(self, limits: Limits) -> dict[str, float]:
        """Scalars for a trial's record and the Pareto plots: mean tip RMSE over the rollouts
        that did not diverge, the worst peak/τ_max and chattering/TV_max over plants and
        joints, and the mean energy as a fraction of full-scale torque held all run,
        (1/3) Σⱼ Eⱼ / (τ_max,j² T). Where a bound is inf, τ_max and TV_max are the plant's
        (``limits.tau_ref``, ``tv_ref``)."""
        ok = ~self.diverged
        if not ok.any():
            return {"tip": math.nan, "value": math.nan, "peak_ratio": math.nan,
                    "tv_ratio": math.nan, "energy": math.nan, "diverged": len(self)}
        tau_ref = np.asarray(limits.tau_ref if limits.tau_ref is not None else limits.tau_max)
        tv_ref = np.asarray(limits.tv_ref if limits.tv_ref is not None else limits.tv_max)
        full = (tau_ref ** 2) * self.duration
        with np.errstate(invalid="ignore", divide="ignore"):
            e_rel = np.where(np.isfinite(full), self.energy[ok] / full, 0.0).mean(axis=1)
            peak = self.peak[ok] / tau_ref
            tv = self.chattering[ok] / tv_ref
        return {"tip": float(np.mean(self.tip[ok])), "value": float(np.mean(self.value[ok])),
                "peak_ratio": float(np.max(peak)), "tv_ratio": float(np.max(tv)),
                "energy": float(np.mean(e_rel)), "diverged": int(np.sum(self.diverged))}

    def to_frame(self) -> pd.DataFrame:
        """One row per rollout: value, tip, diverged, then error_j, peak_j, chattering_j,
        energy_j, excess_j for j = 1, 2, 3."""
        import pandas as pd

        cols: dict[str, Any] = {"rollout": np.arange(len(self)), "value": self.value,
                                "tip": self.tip, "diverged": self.diverged}
        for name in ("error", "peak", "chattering", "energy", "excess"):
            arr = getattr(self, name)
            for j in range(3):
                cols[f"{name}_{j + 1}"] = arr[:, j]
        df = pd.DataFrame(cols)
        df.attrs = {"objective": self.objective, "duration": self.duration}
        return df

    @classmethod
    def from_frame(cls, df: pd.DataFrame, objective: str, duration: float) -> Evaluation:
        def three(name: str) -> np.ndarray:
            return df[[f"{name}_{j}" for j in (1, 2, 3)]].to_numpy(dtype=float)

        return cls(objective, df["value"].to_numpy(dtype=float), df["tip"].to_numpy(dtype=float),
                   three("error"), three("peak"), three("chattering"), three("energy"),
                   three("excess"), df["diverged"].to_numpy(dtype=bool), float(duration))


@njit(cache=True, error_model="numpy")
def rollout_stats(q, q_ref, tau, cmd, rows, kp, k0, k1, q_min, q_max, dt, peak, tv, energy,
                  excess, err, tip):
    """One pass over each saved rollout i (the first ``rows[i]`` samples of a uniform grid of
    step ``dt``): max |τ_cmd| over samples kp … (the peak bound's span), total variation of
    τ per second, ∫τ² dt (trapezoid),
    excursion beyond [q_min, q_max]; over the window's samples k0 … k1 − 1 (only for a rollout
    that ran to the end), the RMS per joint of e = q_d − q and of the tip error
    ‖p(q) − p(q_d)‖ with p(q) = (q3 cos θ1, q3 sin θ1, q2). Outputs (N, 3), tip (N,)."""
    n1 = q_ref.shape[0]
    for i in range(q.shape[0]):
        r = rows[i]
        for j in range(3):
            pk = 0.0
            nan = False
            var = 0.0
            u2 = 0.0
            ex = 0.0
            for k in range(r):
                u = tau[i, k, j]
                c = abs(cmd[i, k, j])
                if k < kp:
                    pass
                elif c > pk:
                    pk = c
                elif c != c:
                    nan = True
                if k > 0:
                    var += abs(u - tau[i, k - 1, j])
                u2 += u * u
                x = q[i, k, j]
                ex = max(ex, x - q_max[j], q_min[j] - x)
            peak[i, j] = pk if r > kp and not nan else np.inf
            tv[i, j] = var / ((r - 1) * dt) if r > 1 else np.nan
            if r > 1:
                energy[i, j] = dt * (u2 - 0.5 * (tau[i, 0, j] ** 2 + tau[i, r - 1, j] ** 2))
            excess[i, j] = ex if r > 0 else np.inf
        if r < n1:
            continue
        m = k1 - k0
        se = np.zeros(3)
        st = 0.0
        for k in range(k0, k1):
            for j in range(3):
                e = q_ref[k, j] - q[i, k, j]
                se[j] += e * e
            th, z, rr = q[i, k, 0], q[i, k, 1], q[i, k, 2]
            thd, zd, rd = q_ref[k, 0], q_ref[k, 1], q_ref[k, 2]
            dx = rr * math.cos(th) - rd * math.cos(thd)
            dy = rr * math.sin(th) - rd * math.sin(thd)
            st += dx * dx + dy * dy + (z - zd) * (z - zd)
        for j in range(3):
            err[i, j] = math.sqrt(se[j] / m)
        tip[i] = math.sqrt(st / m)


def _batch_inputs(sc: Any, spec: VarySpec, items: Sequence[mc_mod.Draw],
                  options: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """simulate_batch's shared and per-rollout keyword arguments, as a sweep's chunk builds
    them (:func:`cyltrack.sweep.montecarlo.run_chunk`)."""
    from cyltrack.sim.disturbance import MeasurementNoise

    kw = dict(sc.run_kwargs())
    kw.pop("seed", None)
    kw.update(options)
    if spec.noise_q is not None or spec.noise_qd is not None:
        kw["noise"] = MeasurementNoise(q_std=(spec.noise_q or 0.0,) * 3,
                                       qd_std=(spec.noise_qd or 0.0,) * 3)
    bkw: dict[str, Any] = {}
    if spec.onset is not None:
        shared = kw.pop("disturbance")
        bkw = {"disturbances": [mc_mod._shift_onset(shared, d.onset or 0.0) for d in items]}
    return kw, bkw


def evaluate(sc: Any, controller: str, gains: Mapping[str, Any], items: Sequence[mc_mod.Draw],
             *, spec: VarySpec, duration: float, window: tuple[float, float],
             objective: str = "tip_rmse", options: Mapping[str, Any] | None = None,
             max_bytes: int = MAX_BYTES, peak_from: float = 0.0) -> Evaluation:
    """Run ``controller`` with ``gains`` on the drawn plants ``items`` and measure what the
    objective and the constraints read (:class:`Evaluation`; the peak from ``peak_from`` s on).
    ``options`` go to :func:`cyltrack.simulate_batch` (e.g. ``dt_control``, ``delay_steps``)."""
    from cyltrack import metrics
    from cyltrack.sim.batch import simulate_batch

    if objective not in OBJECTIVES:
        raise ValueError(f"objective: must be one of {list(OBJECTIVES)}, got {objective!r}")
    ctrl = control.make(controller, **dict(gains))
    opts = dict(options or {})
    dt_raw = opts.get("dt_control", dict(sc.run_kwargs()).get("dt_control"))
    dt = 1e-3 if dt_raw is None else float(dt_raw)
    n1 = int(round(duration / dt)) + 1
    per_rollout = n1 * (12 + len(ctrl.diag_names)) * 8
    chunk = max(1, min(len(items), int(max_bytes) // per_rollout))
    if chunk >= 64:
        chunk -= chunk % 64  # whole groups of the engine's lanes
    N = len(items)
    out = {k: np.full((N, 3), np.nan) for k in ("error", "peak", "chattering", "energy",
                                                 "excess")}
    tip = np.full(N, np.nan)
    diverged = np.zeros(N, dtype=bool)
    q_min = np.asarray(sc.plant.params.q_min, dtype=np.float64)
    q_max = np.asarray(sc.plant.params.q_max, dtype=np.float64)
    value = np.full(N, np.nan)
    joint_metric = {"rmse": metrics.rmse, "iae": metrics.iae, "ise": metrics.ise,
                    "itae": metrics.itae}
    for a in range(0, N, chunk):
        part = list(items[a:a + chunk])
        kw, bkw = _batch_inputs(sc, spec, part, opts)
        with mc_mod._BATCH_LOCK:
            res = simulate_batch([d.plant for d in part], ctrl, sc.reference, duration,
                                 seeds=[d.sim_seed for d in part],
                                 disturbance_scale=np.array([[d.dist_scale] * 3 for d in part]),
                                 save="trajectory", **bkw, **kw)
        tr = res.trajectories
        assert tr is not None
        # the window's samples as cyltrack.metrics selects them (contiguous on a uniform grid)
        idx = np.flatnonzero(metrics.window_mask(res.t, window))
        b = a + len(part)
        rows = np.ascontiguousarray(res.status[:, 0], dtype=np.int64)
        # the first sample at or after peak_from (a rounding's tolerance on the grid)
        kp = int(np.searchsorted(res.t, float(peak_from) - 1e-9 * max(1.0, duration)))
        rollout_stats(tr["q"], res.q_d, tr["tau"], tr["tau_cmd"], rows, kp, int(idx[0]),
                      int(idx[-1]) + 1, q_min, q_max, float(res.t[1] - res.t[0]),
                      out["peak"][a:b], out["chattering"][a:b], out["energy"][a:b],
                      out["excess"][a:b], out["error"][a:b], tip[a:b])
        diverged[a:b] = res.status[:, 1].astype(bool)
        for i in range(len(part)):
            if diverged[a + i]:
                out["error"][a + i] = np.nan
                tip[a + i] = np.nan
            elif objective == "tip_rmse":
                value[a + i] = tip[a + i]
            else:
                e = res.q_d - tr["q"][i]
                value[a + i] = float(np.sum(joint_metric[objective](res.t, e, window=window)))
    return Evaluation(objective, value, tip, out["error"], out["peak"], out["chattering"],
                      out["energy"], out["excess"], diverged, float(duration))


# -- studies --------------------------------------------------------------------------------------
def _sampler(seed: int, replicate: int, done: int) -> Any:
    import optuna

    s = int(np.random.SeedSequence((int(seed), int(replicate), int(done))).generate_state(1)[0])
    with warnings.catch_warnings():
        # constraints_func: deprecated by Optuna 5 (to go in 7) for Trial.set_constraint, which
        # reads and writes the storage once per constraint (0.15 s a trial for the eight, on
        # SQLite); this hook stores the list at once. When it goes: set_constraint in _record.
        warnings.simplefilter("ignore", FutureWarning)
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return optuna.samplers.TPESampler(seed=s, multivariate=True, constant_liar=False,
                                          constraints_func=_constraints_of)


def _constraints_of(trial: Any) -> list[float]:
    return list(trial.user_attrs["constraints"])


def _storage(url: str) -> Any:
    """An Optuna storage for ``url``; an SQLite file with ``PRAGMA synchronous=OFF`` on every
    connection. A trial makes some 40 commits (each parameter, attribute and constraint is
    one), and with SQLite's default each waits for the disk: 20 ms apiece here, 0.9 s per
    trial, three times the trial's own rollouts. Without the wait a killed process still
    leaves a sound file; an operating-system crash or power loss may corrupt it (delete it and
    run again: the study starts over)."""
    import optuna

    if not url.startswith("sqlite:"):
        return url
    from sqlalchemy import event

    st = optuna.storages.RDBStorage(url)

    def no_fsync(con: Any, _record: Any) -> None:
        con.execute("PRAGMA synchronous=OFF")

    event.listen(st.engine, "connect", no_fsync)
    st.engine.dispose()  # connections opened before the listener are not reused
    return st


def _complete(study: Any) -> list[Any]:
    import optuna

    return [t for t in study.get_trials(deepcopy=False)
            if t.state == optuna.trial.TrialState.COMPLETE]


def _check_trials(trials: Any) -> int:
    return validation.integer("trials", trials, minimum=0)


@dataclass(frozen=True)
class Setup:
    """A study's fixed inputs, shared by its trials and the defaults' check."""

    scenario: Any
    controller: str
    base: dict[str, Any]
    space: dict[str, tuple[float, float]]
    spec: VarySpec
    plants: list[mc_mod.Draw]
    duration: float
    window: tuple[float, float]
    objective: str
    limits: Limits
    divergence_value: float
    options: dict[str, Any] = field(default_factory=dict)
    max_bytes: int = MAX_BYTES

    def evaluate(self, gains: Mapping[str, Any], items: Sequence[mc_mod.Draw] | None = None,
                 options: Mapping[str, Any] | None = None) -> Evaluation:
        return evaluate(self.scenario, self.controller, gains,
                        self.plants if items is None else items, spec=self.spec,
                        duration=self.duration, window=self.window, objective=self.objective,
                        options={**self.options, **dict(options or {})},
                        max_bytes=self.max_bytes, peak_from=self.limits.peak_from)


def setup(scenario: Any, controller: str, *, objective: str = "tip_rmse", mc: int = 8,
          vary: str | Mapping[str, Any] | VarySpec | None = None, seed: int = 0,
          duration: float | None = None, constraints: Constraints | None = None,
          space: Mapping[str, Sequence[float]] | None = None,
          divergence_value: float = DIVERGENCE_VALUE, max_bytes: int = MAX_BYTES,
          **options: Any) -> Setup:
    """Validate a study's inputs (no simulation) and draw its tuning plants."""
    if objective not in OBJECTIVES:
        raise ValueError(f"objective: must be one of {list(OBJECTIVES)}, got {objective!r}")
    dv = validation.real("divergence_value", divergence_value)
    if not (math.isfinite(dv) and dv >= 0):
        raise ValueError(f"divergence_value: must be a finite number >= 0, got "
                         f"{divergence_value!r}")
    if constraints is not None and not isinstance(constraints, Constraints):
        raise ValueError(f"constraints: expected tuning.Constraints or None, got "
                         f"{type(constraints).__name__}")
    sc = mc_mod.resolve_scenario(scenario)
    base = dict((getattr(sc, "gains", None) or {}).get(controller, {}))
    sp = search_space(controller, base) if space is None else _check_space(controller, space,
                                                                           base)
    # plan validates n, seed, the controller, the gains, the duration and the spec
    p0 = mc_mod.plan(sc, mc, controllers=[controller], gains={controller: base}, vary=vary,
                     seed=seed, chunk=mc, duration=duration, options=options)
    task = p0.tasks[0]
    dt = float({**dict(sc.run_kwargs()), **options}.get("dt_control", 1e-3))
    limits = (constraints or Constraints()).resolve(sc.plant, sc)
    if limits.peak_from >= task.duration:
        raise ValueError(f"peak_from: the peak bound must start within the run of "
                         f"{task.duration} s, got {limits.peak_from} s")
    return Setup(sc, controller, base, sp, task.spec, draws(sc, task.spec, int(seed), int(mc), dt),
                 task.duration, objective_window(sc, task.duration), objective, limits,
                 float(divergence_value), dict(options), int(max_bytes))


def _settings(s: Setup, seed: int, replicate: int) -> dict[str, Any]:
    import hashlib

    return {"objective": s.objective, "mc": len(s.plants), "vary": s.spec.as_dict(),
            "seed": int(seed), "replicate": int(replicate), "duration": s.duration,
            "window": list(s.window), "space": {k: list(v) for k, v in s.space.items()},
            "base": {k: list(v) if isinstance(v, tuple) else v for k, v in s.base.items()},
            "limits": s.limits.as_dict(), "divergence_value": s.divergence_value,
            "options": repr(sorted(s.options.items())),
            "scenario_sha256": hashlib.sha256(repr(s.scenario).encode()).hexdigest()}


def _record(trial: Any, ev: Evaluation, limits: Limits) -> bool:
    # three attributes, three storage writes (each is a commit)
    cons = ev.constraint_values(limits)
    trial.set_user_attr("constraints", cons)
    feasible = all(c <= 0.0 for c in cons)
    trial.set_user_attr("feasible", feasible)
    trial.set_user_attr("summary", ev.summary(limits))
    return feasible


def tune_study(scenario: Any, controller: str, *, trials: int = 20, objective: str = "tip_rmse",
               mc: int = 8, vary: str | Mapping[str, Any] | VarySpec | None = None,
               seed: int = 0, replicate: int = 0, duration: float | None = None,
               storage: str | None = None, out: str | Path = "cyltrack-out",
               study_name: str | None = None, constraints: Constraints | None = None,
               space: Mapping[str, Sequence[float]] | None = None,
               divergence_value: float = DIVERGENCE_VALUE, until: bool = False,
               progress: Callable[[int, int], None] | None = None,
               max_bytes: int = MAX_BYTES,
               notify: Callable[[str], None] | None = None,
               **options: Any) -> tuple[optuna.Study, dict[str, Any]]:
    """Add ``trials`` trials (``until``: run until the study holds ``trials`` finished ones) to
    the constrained study of ``controller`` on ``scenario``; return (the Optuna study, the base
    gain overrides it tunes around).

    The objective, constraints and defaults' check are the module docstring's. ``space``
    replaces the search ranges of some parameters (``{"lam_1": (lo, hi)}``); ``storage`` is an
    Optuna storage URL (default ``sqlite:///<out>/tune.db``); calling again with the same
    storage continues the study; RUNNING trials a dead process left are marked failed first
    (:func:`fail_stale`, which tells ``notify``). ``progress(done, target)`` is called after
    each trial (an exception it raises stops the study after that trial, which is kept); an
    interrupt (Ctrl-C) or an error during a trial marks that trial failed and propagates. Other
    keyword arguments go to :func:`cyltrack.simulate_batch`. :func:`study_result` reads the outcome.
    """
    import optuna

    trials = _check_trials(trials)
    s = setup(scenario, controller, objective=objective, mc=mc, vary=vary, seed=seed,
              duration=duration, constraints=constraints, space=space,
              divergence_value=divergence_value, max_bytes=max_bytes, **options)
    replicate = validation.integer("replicate", replicate, minimum=0)
    if storage is None:
        Path(out).mkdir(parents=True, exist_ok=True)
        storage = f"sqlite:///{Path(out) / 'tune.db'}"
    name = study_name or f"{s.scenario.id}:{controller}" + (f":r{replicate}" if replicate else "")
    settings = _settings(s, seed, replicate)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(storage=_storage(storage), study_name=name,
                                direction="minimize", load_if_exists=True)
    stored = study.user_attrs.get("settings")
    if stored is None:
        ev = s.evaluate(s.base)
        study.set_user_attr("defaults", {"value": ev.score(s.divergence_value),
                                         "constraints": ev.constraint_values(s.limits),
                                         "feasible": ev.feasible(s.limits),
                                         **ev.summary(s.limits)})
        study.set_user_attr("settings", settings)
    elif stored != settings:
        diff = next(k for k in settings if stored.get(k) != settings[k])
        raise ValueError(f"storage: study {name!r} in {storage} was made with other settings "
                         f"({diff}: {stored.get(diff)!r} there, {settings[diff]!r} now); use "
                         f"another --storage or study name")

    def run_trial(trial: optuna.Trial) -> float:
        params = {k: trial.suggest_float(k, lo, hi, log=True) for k, (lo, hi) in s.space.items()}
        gains = {**s.base, **gains_from_params(controller, params, s.base)}
        try:
            # the box is per field; a law may constrain its fields jointly (asmc-gain's k0
            # within [k_min, k_max]): a point it rejects is an infeasible trial, not a failed
            # benchmark (the base passed this check when the study began)
            control.make(controller, **gains)
        except ValueError as exc:
            trial.set_user_attr("constraints", [_CAP] * len(CONSTRAINT_NAMES))
            trial.set_user_attr("feasible", False)
            trial.set_user_attr("invalid", str(exc))
            return float(s.divergence_value)
        ev = s.evaluate(gains)
        _record(trial, ev, s.limits)
        return ev.score(s.divergence_value)

    fail_stale(study, notify)
    done = len(_complete(study))
    target = trials if until else done + trials
    while done < target:
        study.sampler = _sampler(seed, replicate, done)
        # ask and tell rather than optimize(): the same trial (optimize asks and tells so), and
        # an interrupt or an error marks it failed without Optuna logging the traceback
        trial = study.ask()
        trial.set_user_attr(PROCESS_ATTR, _process())
        try:
            value = run_trial(trial)
        except BaseException:
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
            raise
        study.tell(trial, value)
        done = len(_complete(study))
        if progress is not None:
            progress(done, target)
    return study, s.base


#: the user attribute that records which process runs a trial: {"host", "pid"}
PROCESS_ATTR = "process"


def _process() -> dict[str, Any]:
    import os
    import socket

    return {"host": socket.gethostname(), "pid": os.getpid()}


def _alive(proc: Mapping[str, Any] | None) -> bool:
    """Whether the process that recorded ``proc`` still runs (on another host: assumed so)."""
    import os
    import socket

    if not proc or proc.get("host") != socket.gethostname():
        return bool(proc)
    try:
        os.kill(int(proc["pid"]), 0)
    except ProcessLookupError:
        return False
    except (OSError, ValueError, TypeError, KeyError):  # PermissionError: it exists
        return True
    return True


def fail_stale(study: optuna.Study, notify: Callable[[str], None] | None = None) -> list[int]:
    """Mark failed the RUNNING trials of ``study`` that a dead process left (killed, or from a
    version that did not record its process): a trial whose process runs on this host and no
    longer exists, or that has no record. Their numbers are returned and ``notify`` is told.
    Trials of live processes (or of another host) are left alone."""
    import optuna

    stale = [t for t in study.get_trials(deepcopy=False,
                                         states=(optuna.trial.TrialState.RUNNING,))
             if not _alive(t.user_attrs.get(PROCESS_ATTR))]
    for t in stale:
        study._storage.set_trial_state_values(t._trial_id, optuna.trial.TrialState.FAIL)
    if stale and notify is not None:
        notify(f"study {study.study_name!r}: trial(s) {[t.number for t in stale]} were left "
               f"running by a process that is gone; marked failed, the study resumes")
    return [t.number for t in stale]


@dataclass(frozen=True)
class StudyResult:
    """A study's outcome: the best feasible trial (else the least infeasible one), and the
    defaults scored alike on the same tuning plants."""

    controller: str
    study_name: str
    replicate: int
    trials: int
    number: int
    value: float
    feasible: bool
    constraints: tuple[float, ...]
    gains: dict[str, Any]
    summary: dict[str, float]
    defaults_value: float
    defaults_feasible: bool
    defaults_constraints: tuple[float, ...]

    @property
    def defaults_better(self) -> bool:
        """The defaults are feasible and no worse than the result (or nothing is feasible)."""
        return self.defaults_feasible and (not self.feasible
                                            or self.defaults_value <= self.value)

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["gains"] = {k: list(v) if isinstance(v, tuple) else v for k, v in self.gains.items()}
        d["constraints"] = list(self.constraints)
        d["defaults_constraints"] = list(self.defaults_constraints)
        d["defaults_better"] = self.defaults_better
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> StudyResult:
        kw = {f.name: d[f.name] for f in fields(cls)}
        kw["gains"] = {k: tuple(v) if isinstance(v, list) else v for k, v in d["gains"].items()}
        kw["constraints"] = tuple(d["constraints"])
        kw["defaults_constraints"] = tuple(d["defaults_constraints"])
        return cls(**kw)


def _violation(t: Any) -> float:
    return float(sum(max(0.0, c) for c in t.user_attrs.get("constraints", [math.inf])))


def study_result(study: optuna.Study, controller: str,
                 base: Mapping[str, Any] | None = None) -> StudyResult:
    """The outcome of a study made by :func:`tune_study`."""
    done = _complete(study)
    if not done:
        raise ValueError("trials: the study has no finished trial yet")
    feasible = [t for t in done if t.user_attrs.get("feasible")]
    if feasible:
        best = min(feasible, key=lambda t: (t.value, t.number))
    else:
        best = min(done, key=lambda t: (_violation(t), t.value, t.number))
    d = study.user_attrs["defaults"]
    settings = study.user_attrs["settings"]
    summary = dict(best.user_attrs.get("summary", {}))
    return StudyResult(controller=controller, study_name=study.study_name,
                       replicate=int(settings.get("replicate", 0)), trials=len(done),
                       number=int(best.number), value=float(best.value),
                       feasible=bool(best.user_attrs.get("feasible", False)),
                       constraints=tuple(best.user_attrs.get("constraints", ())),
                       gains={**dict(base or {}),
                              **gains_from_params(controller, best.params, base)},
                       summary=summary, defaults_value=float(d["value"]),
                       defaults_feasible=bool(d["feasible"]),
                       defaults_constraints=tuple(d["constraints"]))


def best_gains(study: optuna.Study, controller: str,
               base: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The gains of :func:`study_result` (the best feasible trial, else the least infeasible)
    as an override dict."""
    return study_result(study, controller, base).gains


def trials_frame(study: optuna.Study) -> pd.DataFrame:
    """``study.trials_dataframe()`` (number, value, ``params_<field>_<j>``,
    ``user_attrs_feasible``, ``user_attrs_constraints`` (:data:`CONSTRAINT_NAMES`),
    ``user_attrs_summary`` (:meth:`Evaluation.summary`), state …)."""
    return study.trials_dataframe()


def tune(scenario: Any, controller: str, **kwargs: Any) -> pd.DataFrame:
    """:func:`tune_study`, returning the study's trials (:func:`trials_frame`)."""
    study, _ = tune_study(scenario, controller, **kwargs)
    return trials_frame(study)


# -- several seeds, judged on held-out plants ------------------------------------------------------
@dataclass(frozen=True)
class TuneResult:
    """:func:`tune_seeds`' outcome. ``chosen`` is the replicate whose result scores best on the
    tuning plants among the feasible ones (else the least infeasible); ``heldout`` its
    evaluation on the held-out plants, ``heldout_defaults`` the defaults', ``heldout_replicates``
    every replicate's (the spread); ``ratio`` mean(defaults) / mean(chosen) of the held-out
    objective over the rollouts where neither diverged (> 1: the tuned set is lower).

    ``kept`` is the set returned (:func:`kept`): ``"r<k>"`` (a replicate's result), ``"defaults"``
    or None; ``kept_gains`` its gains. No set is returned that breaks a constraint on the held-out
    plants: where every candidate does, ``kept`` is None (without held-out plants, the chosen
    replicate's label)."""

    studies: tuple[StudyResult, ...]
    chosen: StudyResult
    limits: Limits
    heldout: Evaluation | None
    heldout_defaults: Evaluation | None
    heldout_replicates: tuple[Evaluation, ...]
    ratio: PairedRatio | None
    kept: str | None = None
    kept_gains: dict[str, Any] | None = None

    @property
    def defaults_better(self) -> bool:
        """The defaults beat the result on the tuning plants (feasible and no worse), or on the
        held-out plants (feasible there and a lower mean objective)."""
        if self.chosen.defaults_better:
            return True
        if self.heldout is None or self.heldout_defaults is None:
            return False
        d, c = self.heldout_defaults, self.heldout
        if not d.feasible(self.limits):
            return False
        return (not c.feasible(self.limits)) or d.score() < c.score()


def ranked(results: Sequence[StudyResult]) -> list[StudyResult]:
    """The replicates in the order :func:`choose` prefers them: the feasible by J, then the
    infeasible by their violation."""
    def key(r: StudyResult) -> tuple[float, ...]:
        if r.feasible:
            return (0.0, r.value, r.replicate)
        return (1.0, sum(max(0.0, c) for c in r.constraints), r.value, r.replicate)

    return sorted(results, key=key)


def choose(results: Sequence[StudyResult]) -> StudyResult:
    """The replicate to keep: the lowest J among the feasible, else the least violation."""
    return ranked(results)[0]


def kept(results: Sequence[StudyResult], heldout: Mapping[str, Evaluation],
         limits: Limits) -> str | None:
    """The gain set to return, judged on the held-out plants: the first of the replicates in
    :func:`ranked` order, then the defaults (``heldout`` keys ``"r<k>"`` and ``"defaults"``),
    whose held-out evaluation meets every constraint; None if none does. A set feasible on the
    tuning plants can break a bound on a plant it never saw; it is then not returned."""
    for label in [f"r{r.replicate}" for r in ranked(results)
                  if r.feasible] + ["defaults"]:
        ev = heldout.get(label)
        if ev is not None and ev.feasible(limits):
            return label
    return None


def paired(a: Evaluation, b: Evaluation, seed: int = 0) -> PairedRatio | None:
    """stats.paired_ratio of b's over a's objective on the rollouts where neither diverged
    (None if fewer than 2 such pairs, or a's mean is 0)."""
    from cyltrack.stats import paired_ratio

    ok = ~a.diverged & ~b.diverged & np.isfinite(a.value) & np.isfinite(b.value)
    if ok.sum() < 2 or not np.any(a.value[ok] > 0):
        return None
    with warnings.catch_warnings():
        # a degenerate BCa (few pairs) falls back to the percentile interval in paired_ratio
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.filterwarnings("ignore", message=".*BCa confidence interval cannot")
        return paired_ratio(a.value[ok], b.value[ok], seed=seed)


def tune_seeds(scenario: Any, controller: str, *, seeds: int = 3, holdout: int = 32,
               trials: int = 20, seed: int = 0, storage: str | None = None,
               out: str | Path = "cyltrack-out", **kwargs: Any) -> TuneResult:
    """``seeds`` independent studies (replicates 0 … seeds − 1, each given ``trials`` more
    trials), the best kept (:func:`choose`), then every replicate's result and the defaults
    evaluated on ``holdout`` held-out plants (0: none). Other keyword arguments as
    :func:`tune_study`."""
    seeds = validation.integer("seeds", seeds, minimum=1)
    holdout = validation.integer("holdout", holdout, minimum=0)
    for key in ("study_name", "replicate"):
        if key in kwargs:
            raise ValueError(f"{key}: tune_seeds names and numbers its studies itself "
                             f"(<scenario>:<controller>:r<k>)")
    results = []
    for k in range(seeds):
        study, base = tune_study(scenario, controller, trials=trials, seed=seed, replicate=k,
                                 storage=storage, out=out, **kwargs)
        results.append(study_result(study, controller, base))
    chosen = choose(results)
    opts = {k: v for k, v in kwargs.items() if k not in ("progress", "until", "notify")}
    s = setup(scenario, controller, seed=seed, **opts)
    if holdout == 0:
        return TuneResult(tuple(results), chosen, s.limits, None, None, (), None,
                          f"r{chosen.replicate}", chosen.gains)
    dt = float({**dict(s.scenario.run_kwargs()), **s.options}.get("dt_control", 1e-3))
    held = draws(s.scenario, s.spec, holdout_seed(seed), holdout, dt)
    reps = tuple(s.evaluate(r.gains, held) for r in results)
    ev = reps[results.index(chosen)]
    ev_def = s.evaluate(s.base, held)
    label = kept(results, {**{f"r{r.replicate}": e for r, e in zip(results, reps, strict=True)},
                           "defaults": ev_def}, s.limits)
    gains = (None if label is None else dict(s.base) if label == "defaults" else
             next(r.gains for r in results if f"r{r.replicate}" == label))
    return TuneResult(tuple(results), chosen, s.limits, ev, ev_def, reps, paired(ev, ev_def),
                      label, gains)


__all__ = ["CONSTRAINT_NAMES", "DEFAULT_BANDWIDTH", "OBJECTIVES", "SEARCH_SPACES", "SPREAD",
           "Constraints", "Evaluation", "Limits", "Setup", "StudyResult", "TuneResult",
           "best_gains", "choose", "draws", "evaluate", "gains_from_params", "holdout_seed",
           "kept", "objective_window", "ranked", "paired", "search_space", "tuned_fields",
           "setup", "study_result",
           "toml_snippet", "trials_frame", "tune", "tune_seeds", "tune_study"]
