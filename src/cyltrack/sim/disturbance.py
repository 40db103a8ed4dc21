"""Disturbances and measurement noise: configuration of a run, sampled on the control grid.

A disturbance is a generalised force d(t) added to the plant's input,
M q̈ + C q̇ + G + F = τ + d (positive d pushes the joint toward increasing q). Joints are numbered
1-3 as in the paper ("a disturbance at joint 3"). Every class has ``sample(t, rng) -> (N, 3)``;
only :class:`BandLimitedNoise` draws from ``rng``. A list of disturbances adds up.

Units: N·m on joint 1, N on joints 2 and 3; times in s; frequencies in Hz.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from cyltrack import validation as v
from cyltrack.validation import FloatArray


def _joint(joint: int) -> int:
    if not v.is_integer(joint):
        raise v.ArgumentTypeError(f"joint: expected an integer 1, 2 or 3, got {joint!r}")
    if not 1 <= joint <= 3:
        raise ValueError(f"joint: must be 1, 2 or 3, got {joint!r}")
    return int(joint)


def _window(onset: float, end: float | None) -> tuple[float, float]:
    t0 = v.nonnegative("onset", onset)
    t1 = math.inf if end is None else v.finite("end", end)
    if t1 <= t0:
        raise ValueError(f"end: must be after onset = {t0}, got {t1}")
    return t0, t1


TIME_TOL = 1e-9  # s


class _Base:
    joint: int
    onset: float
    end: float | None

    def _stop(self) -> float:
        return math.inf if self.end is None else self.end

    def _profile(self, tl: FloatArray, t: FloatArray, rng: np.random.Generator) -> FloatArray:
        raise NotImplementedError

    def sample(self, t: FloatArray, rng: np.random.Generator | None = None) -> FloatArray:
        t = np.asarray(t, dtype=np.float64)
        out = np.zeros((t.shape[0], 3))
        # times within TIME_TOL of a sample count as that sample: onset + width (or an end time)
        # computed in floating point may land a hair either side of the grid point it names
        t1 = self._stop()
        active = (t >= self.onset - TIME_TOL) & (t < t1 - TIME_TOL)
        gen = rng if rng is not None else np.random.default_rng(0)
        out[:, self.joint - 1] = np.where(active, self._profile(t - self.onset, t, gen), 0.0)
        return out

    def describe(self) -> dict[str, Any]:
        return {"kind": type(self).__name__.lower(), **asdict(self)}  # type: ignore[call-overload]


@dataclass(frozen=True)
class Step(_Base):
    """d_j(t) = amplitude for onset ≤ t < end."""

    joint: int
    amplitude: float
    onset: float = 0.0
    end: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "joint", _joint(self.joint))
        v.finite("amplitude", self.amplitude)
        _window(self.onset, self.end)

    def _profile(self, tl: FloatArray, t: FloatArray, rng: np.random.Generator) -> FloatArray:
        return np.full_like(tl, self.amplitude)


@dataclass(frozen=True)
class Pulse(_Base):
    """d_j(t) = amplitude for onset ≤ t < onset + width."""

    joint: int
    amplitude: float
    onset: float
    width: float
    end: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "joint", _joint(self.joint))
        v.finite("amplitude", self.amplitude)
        v.positive("width", self.width)
        _window(self.onset, self.end)

    def _profile(self, tl: FloatArray, t: FloatArray, rng: np.random.Generator) -> FloatArray:
        return np.full_like(tl, self.amplitude)

    def _stop(self) -> float:
        stop = self.onset + self.width
        return stop if self.end is None else min(stop, self.end)


@dataclass(frozen=True)
class Sine(_Base):
    """d_j(t) = amplitude · sin(2π f (t − onset) + phase) for onset ≤ t < end."""

    joint: int
    amplitude: float
    frequency: float
    onset: float = 0.0
    end: float | None = None
    phase: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "joint", _joint(self.joint))
        v.finite("amplitude", self.amplitude)
        v.positive("frequency", self.frequency)
        v.finite("phase", self.phase)
        _window(self.onset, self.end)

    def _profile(self, tl: FloatArray, t: FloatArray, rng: np.random.Generator) -> FloatArray:
        return self.amplitude * np.sin(2 * np.pi * self.frequency * tl + self.phase)


@dataclass(frozen=True)
class Ramp(_Base):
    """d_j(t) = slope · (t − onset) for onset ≤ t < end (units per second)."""

    joint: int
    slope: float
    onset: float = 0.0
    end: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "joint", _joint(self.joint))
        v.finite("slope", self.slope)
        _window(self.onset, self.end)

    def _profile(self, tl: FloatArray, t: FloatArray, rng: np.random.Generator) -> FloatArray:
        return self.slope * tl


@dataclass(frozen=True)
class BandLimitedNoise(_Base):
    """Gaussian noise of standard deviation ``std`` band-limited to ``bandwidth`` Hz.

    Built as a random-phase multisine: ``n`` sinusoids at frequencies uniform in [0, bandwidth),
    random phases, each of amplitude std·√(2/n), so the process has variance std² and no power
    above ``bandwidth`` (Pintelon & Schoukens, *System Identification*, 2nd ed., 2012, ch. 2).
    Drawn from the run's seeded generator.
    """

    joint: int
    std: float
    bandwidth: float
    onset: float = 0.0
    end: float | None = None
    n: int = 64

    def __post_init__(self) -> None:
        object.__setattr__(self, "joint", _joint(self.joint))
        v.nonnegative("std", self.std)
        v.positive("bandwidth", self.bandwidth)
        object.__setattr__(self, "n", v.integer("n", self.n, minimum=1,
                                                limit="noise_components"))
        _window(self.onset, self.end)

    def _profile(self, tl: FloatArray, t: FloatArray, rng: np.random.Generator) -> FloatArray:
        f = rng.uniform(0.0, self.bandwidth, self.n)
        ph = rng.uniform(0.0, 2 * np.pi, self.n)
        a = self.std * math.sqrt(2.0 / self.n)
        return a * np.sin(2 * np.pi * np.outer(tl, f) + ph).sum(axis=1)


Disturbance = Step | Pulse | Sine | Ramp | BandLimitedNoise


def check_disturbances(items: Any, name: str = "disturbance") -> list[Disturbance]:
    """``items`` (None, one disturbance or a sequence of them) as a list, or raise
    :class:`~cyltrack.validation.ArgumentTypeError` naming ``name`` or the item."""
    if items is None:
        return []
    if isinstance(items, _Base):
        return [items]  # type: ignore[list-item]
    if isinstance(items, str | bytes) or not isinstance(items, Sequence):
        raise v.ArgumentTypeError(f"{name}: expected Step, Pulse, Sine, Ramp, BandLimitedNoise, "
                                  f"a list of them or None, got {items!r}")
    for i, d in enumerate(items):
        if not isinstance(d, _Base):
            raise v.ArgumentTypeError(f"{name}[{i}]: expected Step, Pulse, Sine, Ramp or "
                                      f"BandLimitedNoise, got {type(d).__name__}")
    return list(items)


def sample_disturbances(items: Disturbance | Sequence[Disturbance] | None, t: FloatArray,
                        rng: np.random.Generator) -> FloatArray:
    """Sum of the disturbances on grid t, shape (len(t), 3)."""
    out = np.zeros((np.asarray(t).shape[0], 3))
    for d in check_disturbances(items):
        out += d.sample(t, rng)
    return out


@dataclass(frozen=True)
class MeasurementNoise:
    """White Gaussian noise on the measured q and q̇, standard deviations per joint.

    q_std in (rad, m, m), qd_std in (rad/s, m/s, m/s). The law sees q + n_q, q̇ + n_q̇; the plant
    and the recorded state are the true ones.
    """

    q_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    qd_std: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "q_std", v.triple("q_std", self.q_std, lower=0.0))
        object.__setattr__(self, "qd_std", v.triple("qd_std", self.qd_std, lower=0.0))

    def sample(self, n: int, rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
        nq = rng.standard_normal((n, 3)) * np.asarray(self.q_std)
        nqd = rng.standard_normal((n, 3)) * np.asarray(self.qd_std)
        return np.ascontiguousarray(nq), np.ascontiguousarray(nqd)

    def describe(self) -> dict[str, Any]:
        return {"q_std": list(self.q_std), "qd_std": list(self.qd_std)}
