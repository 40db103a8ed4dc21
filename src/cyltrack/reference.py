"""Desired joint trajectories q_d(t), q̇_d(t), q̈_d(t) with analytic derivatives.

This layer knows nothing of the plant: a reference is a small frozen, validated object that maps
times to desired joint positions, velocities and accelerations of the three joints

    q = [θ1 (rad), q2 (m), q3 (m)],   q̇ in [rad/s, m/s, m/s],   q̈ in [rad/s², m/s², m/s²].

Every reference offers::

    ref.sample(t)   -> (q_d, qd_d, qdd_d), each float64, C-contiguous, shape (len(t), 3)
    ref.at(t)       -> the same for one time, three (3,) arrays
    ref.start       -> q_d(0), the default initial state of a simulation
    ref.describe()  -> JSON-serialisable dict {"type": kind, **parameters}; from_dict() inverts it

The derivatives are those of the stated formula (closed forms or exact derivatives of the
interpolating piecewise polynomial), never finite differences. The classes:

==================  ===========================================================================
``Constant``        set-point q_d = value, zero derivatives
``Sinusoid``        q_d = offset + amplitude·sin(2πft + phase) per joint (the paper's sinusoid is
                    ``Sinusoid(amplitude=1, frequency=1)``)
``Uncertain``       a seeded, bounded, band-limited random multisine (the paper's undefined
                    "uncertain desired trajectory")
``Quintic``         minimum-jerk point-to-point move, held at both ends
``ViaPoints``       C4 quintic interpolating spline through via-points, at rest at both ends
``Piecewise``       references played one after another, each in its own local time
``Sampled``         interpolation of sampled arrays (e.g. a G-code toolpath)
==================  ===========================================================================

``sample_on_grid`` samples a reference on the simulator's grid t_k = k·dt; ``make`` and
``from_dict`` build references from configuration data.
"""

from __future__ import annotations

import inspect
import json
import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cyltrack import validation

if TYPE_CHECKING:
    from scipy.interpolate import BPoly, BSpline, PPoly

# scipy.interpolate is imported where a spline is built (ViaPoints, Sampled), not with the
# module: most runs never need it, and it costs ~0.1 s of `import cyltrack`

FloatArray = NDArray[np.float64]
Triple = tuple[float, float, float]
Trajectory = tuple[FloatArray, FloatArray, FloatArray]

__all__ = [
    "Constant",
    "Piecewise",
    "Quintic",
    "Reference",
    "Sampled",
    "Sinusoid",
    "Uncertain",
    "ViaPoints",
    "from_dict",
    "kinds",
    "make",
    "sample_on_grid",
]

N_JOINTS = 3


# --------------------------------------------------------------------------------------------
# argument checks local to this layer (the shared ones live in cyltrack.validation)


def _per_joint(name: str, value: ArrayLike, *, lower: float | None = None,
               strict: bool = False) -> Triple:
    """A scalar (broadcast to every joint) or a 3-vector of finite numbers, optionally bounded."""
    if np.ndim(value) == 0 and not isinstance(value, list | tuple):
        return validation.triple(name, (validation.real(name, value),) * N_JOINTS, lower=lower,
                                 strict=strict)
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a real number or {N_JOINTS} real numbers, "
                         f"got {value!r}") from exc
    if arr.shape != (N_JOINTS,):
        raise ValueError(f"{name}: expected a scalar or shape ({N_JOINTS},), got shape "
                         f"{arr.shape}")
    return validation.triple(name, arr, lower=lower, strict=strict)


def _integer(name: str, value: Any, *, minimum: int, limit: str | None = None) -> int:
    return validation.integer(name, value, minimum=minimum, limit=limit)


def _times(name: str, value: ArrayLike, *, increasing: bool = False,
           min_length: int = 0) -> FloatArray:
    """A finite 1-D float64 array (strictly increasing if asked)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a 1-D array of real numbers, got {value!r}") from exc
    if arr.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D array, got shape {arr.shape}")
    if arr.size < min_length:
        raise ValueError(f"{name}: needs at least {min_length} entries, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: must be finite, entries {np.flatnonzero(~np.isfinite(arr))} "
                         "are not")
    if increasing and arr.size > 1 and not np.all(np.diff(arr) > 0.0):
        k = int(np.flatnonzero(np.diff(arr) <= 0.0)[0])
        raise ValueError(f"{name}: must be strictly increasing, but {name}[{k + 1}] = "
                         f"{arr[k + 1]} <= {name}[{k}] = {arr[k]}")
    return np.ascontiguousarray(arr)


def _joint_table(name: str, value: ArrayLike, n_rows: int | None = None,
                 *, min_rows: int = 0) -> FloatArray:
    """A finite (n, 3) float64 array (one row per time, one column per joint)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected an (n, {N_JOINTS}) array of real numbers, "
                         f"got {value!r}") from exc
    if arr.ndim != 2 or arr.shape[1] != N_JOINTS:
        raise ValueError(f"{name}: expected shape (n, {N_JOINTS}), got shape {arr.shape}")
    if n_rows is not None and arr.shape[0] != n_rows:
        raise ValueError(f"{name}: expected {n_rows} rows (one per time), got {arr.shape[0]}")
    if arr.shape[0] < min_rows:
        raise ValueError(f"{name}: needs at least {min_rows} rows, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        rows = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
        raise ValueError(f"{name}: must be finite, rows {rows} are not")
    return np.ascontiguousarray(arr)


def _frozen(arr: FloatArray) -> FloatArray:
    arr = np.array(arr, dtype=np.float64, order="C", copy=True)
    arr.flags.writeable = False
    return arr


def _zeros(n: int) -> FloatArray:
    return np.zeros((n, N_JOINTS), dtype=np.float64)


def _minimum_jerk(s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The quintic blend p(s) = 10s³ − 15s⁴ + 6s⁵ on s ∈ [0, 1] and its s-derivatives.

    p(0) = 0, p(1) = 1, p' = p'' = 0 at both ends; max p' = p'(½) = 15/8,
    max |p''| = p''((3 − √3)/6) = 10/√3. ``s`` must already be clipped to [0, 1].
    """
    s2 = s * s
    p = s2 * s * (10.0 + s * (-15.0 + 6.0 * s))
    dp = 30.0 * s2 * (1.0 - s) ** 2
    ddp = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s)
    return p, dp, ddp


# --------------------------------------------------------------------------------------------
# the base class


class Reference(ABC):
    """A desired joint trajectory with analytic first and second derivatives.

    Subclasses implement ``_evaluate(t)`` for a validated finite 1-D ``t`` and ``describe()``.
    Equality and hashing go through ``describe()``: two references are equal when they have the
    same type and the same full configuration.
    """

    kind: str = ""

    @abstractmethod
    def _evaluate(self, t: FloatArray) -> Trajectory:
        """q_d, q̇_d, q̈_d at the times ``t`` (finite, 1-D), each of shape (len(t), 3)."""

    @abstractmethod
    def describe(self) -> dict[str, Any]:
        """The full configuration as JSON-serialisable data: ``{"type": kind, **params}``."""

    def sample(self, t: ArrayLike) -> Trajectory:
        """Desired (q_d, q̇_d, q̈_d) at the times ``t`` [s]; each float64, C-contiguous, (n, 3)."""
        tt = _times("t", t)
        out = self._evaluate(tt)
        return (np.ascontiguousarray(out[0], dtype=np.float64),
                np.ascontiguousarray(out[1], dtype=np.float64),
                np.ascontiguousarray(out[2], dtype=np.float64))

    def at(self, t: float) -> Trajectory:
        """Desired (q_d, q̇_d, q̈_d) at one time ``t`` [s], three (3,) arrays."""
        tt = validation.finite("t", t)
        q, qd, qdd = self.sample(np.array([tt]))
        return q[0].copy(), qd[0].copy(), qdd[0].copy()

    @property
    def start(self) -> FloatArray:
        """q_d(0), used as the default initial state of a rollout."""
        return self.at(0.0)[0]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Reference):
            return NotImplemented
        return type(self) is type(other) and self.describe() == other.describe()

    def __hash__(self) -> int:
        return hash((type(self).__name__, json.dumps(self.describe(), sort_keys=True)))


# --------------------------------------------------------------------------------------------
# analytic references


@dataclass(frozen=True, init=False, eq=False)
class Constant(Reference):
    """Set-point q_d(t) = value for all t; q̇_d = q̈_d = 0.

    ``value`` is a scalar (every joint) or a 3-vector [rad, m, m].
    """

    value: Triple
    kind = "constant"

    def __init__(self, value: ArrayLike) -> None:
        object.__setattr__(self, "value", _per_joint("value", value))

    def _evaluate(self, t: FloatArray) -> Trajectory:
        q = np.empty((t.size, N_JOINTS))
        q[:] = self.value
        return q, _zeros(t.size), _zeros(t.size)

    def describe(self) -> dict[str, Any]:
        return {"type": self.kind, "value": list(self.value)}


@dataclass(frozen=True, init=False, eq=False)
class Sinusoid(Reference):
    """Per joint j: q_d,j(t) = o_j + a_j sin(ω_j t + φ_j), ω_j = 2π f_j.

    q̇_d,j = a_j ω_j cos(ω_j t + φ_j),  q̈_d,j = −a_j ω_j² sin(ω_j t + φ_j).

    Each argument is a scalar (broadcast to the three joints) or a 3-vector: ``amplitude`` a
    [rad, m, m], ``frequency`` f > 0 [Hz], ``offset`` o [rad, m, m], ``phase`` φ [rad]. The
    paper's sinusoid θ1 = q2 = q3 = sin(2πt) is ``Sinusoid(amplitude=1, frequency=1)``; the one
    inside the arm's limits is ``Sinusoid((π/6, 0.15, 0.15), 1, offset=(0, 0.375, 0.6))``.
    """

    amplitude: Triple
    frequency: Triple
    offset: Triple
    phase: Triple
    kind = "sinusoid"

    def __init__(self, amplitude: ArrayLike, frequency: ArrayLike, offset: ArrayLike = 0.0,
                 phase: ArrayLike = 0.0) -> None:
        object.__setattr__(self, "amplitude", _per_joint("amplitude", amplitude))
        object.__setattr__(self, "frequency",
                           _per_joint("frequency", frequency, lower=0.0, strict=True))
        object.__setattr__(self, "offset", _per_joint("offset", offset))
        object.__setattr__(self, "phase", _per_joint("phase", phase))

    def _evaluate(self, t: FloatArray) -> Trajectory:
        a = np.asarray(self.amplitude)
        w = 2.0 * np.pi * np.asarray(self.frequency)
        arg = t[:, None] * w + np.asarray(self.phase)
        s, c = np.sin(arg), np.cos(arg)
        return np.asarray(self.offset) + a * s, a * w * c, -a * w * w * s

    def describe(self) -> dict[str, Any]:
        return {"type": self.kind, "amplitude": list(self.amplitude),
                "frequency": list(self.frequency), "offset": list(self.offset),
                "phase": list(self.phase)}


@dataclass(frozen=True, init=False, eq=False)
class Uncertain(Reference):
    r"""A seeded, smooth, bounded, band-limited random trajectory (a random-phase multisine).

    The paper's "uncertain desired trajectory" is not defined there; this is ours. Per joint j,
    with H = ``n_harmonics``, B = ``bandwidth`` [Hz], A_j = ``amplitude`` and o_j = ``offset``:

        x_j(t)   = Σ_i a_ji sin(2π f_ji t + φ_ji),                i = 1..H
        q_d,j(t) = o_j + r(t) x_j(t)

    * spectrum: frequencies f_ji drawn uniformly in (0, B] and phases φ_ji uniformly in
      [0, 2π), from ``numpy.random.default_rng(seed)`` (frequencies first, shape (3, H), then
      phases, shape (3, H)); frequencies are sorted per joint. Amplitudes decay with frequency as
      the gain of a first-order low-pass with corner f_c = B/4,
      w_ji = 1/√(1 + (f_ji/f_c)²), and are scaled so that Σ_i a_ji = A_j exactly:
      a_ji = A_j w_ji / Σ_k w_jk. The signal has no content above B (random-phase multisines as
      band-limited excitation: R. Pintelon and J. Schoukens, *System Identification: A Frequency
      Domain Approach*, 2nd ed., Wiley-IEEE, 2012, ch. 2).
    * smooth start: r(t) = p(t/τ) for t < τ and r = 1 after, with the minimum-jerk blend
      p(s) = 10s³ − 15s⁴ + 6s⁵ and τ = ``ramp_time`` [s] (τ = 0: no ramp, r ≡ 1). Hence
      q_d(0) = o, q̇_d(0) = 0 and q̈_d(0) = 0 exactly, and q_d is C2 at t = τ (p' = p'' = 0 at
      s = 1); everywhere else it is C∞. For t ≥ τ the trajectory is exactly the multisine.
      For t < 0, r = 0: the reference rests at the offset.
    * bounds (triangle inequality; 0 ≤ r ≤ 1, |r'| ≤ 15/(8τ), |r''| ≤ 10/(√3 τ²)):

        |q_d,j − o_j| ≤ A_j                                           (for all t)
        V_j = 2π Σ_i f_ji a_ji ≤ 2π B A_j,  S_j = (2π)² Σ_i f_ji² a_ji ≤ (2π B)² A_j
        |q̇_d,j| ≤ V_j,  |q̈_d,j| ≤ S_j                                  (t ≥ τ)
        |q̇_d,j| ≤ V_j + 15 A_j/(8τ),
        |q̈_d,j| ≤ S_j + (15/(4τ)) V_j + 10 A_j/(√3 τ²)                 (t < τ)

      ``velocity_bound`` and ``acceleration_bound`` return the bounds valid for all t.

    Defaults fit the arm's limits θ1 ∈ [−π, π], q2 ∈ [0.05, 0.70] m, q3 ∈ [0.30, 0.90] m:
    offset (0, 0.375, 0.6), amplitude (π/6, 0.15, 0.15), bandwidth 1 Hz (the same envelope and
    top frequency as the in-limits sinusoid of the paper's scenario), 8 harmonics, τ = 1 s.
    """

    seed: int
    bandwidth: float
    amplitude: Triple
    offset: Triple
    n_harmonics: int
    ramp_time: float
    frequencies: FloatArray = field(repr=False)  # (3, H) [Hz]
    amplitudes: FloatArray = field(repr=False)   # (3, H), rows sum to ``amplitude``
    phases: FloatArray = field(repr=False)       # (3, H) [rad]
    kind = "uncertain"

    def __init__(self, seed: int, bandwidth: float = 1.0,
                 amplitude: ArrayLike = (math.pi / 6.0, 0.15, 0.15),
                 offset: ArrayLike = (0.0, 0.375, 0.6), n_harmonics: int = 8,
                 ramp_time: float = 1.0) -> None:
        seed = _integer("seed", seed, minimum=0)
        bandwidth = validation.positive("bandwidth", bandwidth)
        amp = _per_joint("amplitude", amplitude, lower=0.0)
        n_harmonics = _integer("n_harmonics", n_harmonics, minimum=1, limit="harmonics")
        rng = np.random.default_rng(seed)
        # (0, B]: 1 − U with U ∈ [0, 1) never gives 0
        freqs = np.sort(bandwidth * (1.0 - rng.random((N_JOINTS, n_harmonics))), axis=1)
        phases = 2.0 * np.pi * rng.random((N_JOINTS, n_harmonics))
        corner = bandwidth / 4.0
        weights = 1.0 / np.sqrt(1.0 + (freqs / corner) ** 2)
        amps = np.asarray(amp)[:, None] * weights / weights.sum(axis=1, keepdims=True)
        object.__setattr__(self, "seed", seed)
        object.__setattr__(self, "bandwidth", bandwidth)
        object.__setattr__(self, "amplitude", amp)
        object.__setattr__(self, "offset", _per_joint("offset", offset))
        object.__setattr__(self, "n_harmonics", n_harmonics)
        object.__setattr__(self, "ramp_time", validation.nonnegative("ramp_time", ramp_time))
        object.__setattr__(self, "frequencies", _frozen(freqs))
        object.__setattr__(self, "amplitudes", _frozen(amps))
        object.__setattr__(self, "phases", _frozen(phases))

    def multisine(self, t: ArrayLike) -> Trajectory:
        """x(t), ẋ(t), ẍ(t) of the un-ramped multisine (no offset), each (len(t), 3)."""
        tt = _times("t", t)
        x, dx, ddx = _zeros(tt.size), _zeros(tt.size), _zeros(tt.size)
        omega = 2.0 * np.pi * self.frequencies
        for i in range(self.n_harmonics):  # one harmonic at a time: memory O(len(t))
            arg = tt[:, None] * omega[:, i] + self.phases[:, i]
            s, c = np.sin(arg), np.cos(arg)
            a, w = self.amplitudes[:, i], omega[:, i]
            x += a * s
            dx += a * w * c
            ddx -= a * w * w * s
        return x, dx, ddx

    def _ramp(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        tau = self.ramp_time
        if tau == 0.0:
            r = np.where(t < 0.0, 0.0, 1.0)
            return r, np.zeros_like(t), np.zeros_like(t)
        p, dp, ddp = _minimum_jerk(np.clip(t / tau, 0.0, 1.0))
        return p, dp / tau, ddp / tau**2

    def _evaluate(self, t: FloatArray) -> Trajectory:
        x, dx, ddx = self.multisine(t)
        r, dr, ddr = (v[:, None] for v in self._ramp(t))
        q = np.asarray(self.offset) + r * x
        qd = dr * x + r * dx
        qdd = ddr * x + 2.0 * dr * dx + r * ddx
        return q, qd, qdd

    @property
    def velocity_bound(self) -> FloatArray:
        """Per-joint bound on |q̇_d| valid for all t (see the class docstring) [rad/s, m/s]."""
        v = 2.0 * np.pi * np.sum(self.frequencies * self.amplitudes, axis=1)
        if self.ramp_time > 0.0:
            v = v + 15.0 / (8.0 * self.ramp_time) * np.asarray(self.amplitude)
        return v

    @property
    def acceleration_bound(self) -> FloatArray:
        """Per-joint bound on |q̈_d| valid for all t (see the class docstring)."""
        v = 2.0 * np.pi * np.sum(self.frequencies * self.amplitudes, axis=1)
        s = (2.0 * np.pi) ** 2 * np.sum(self.frequencies**2 * self.amplitudes, axis=1)
        tau = self.ramp_time
        if tau > 0.0:
            s = s + 15.0 / (4.0 * tau) * v + 10.0 / (math.sqrt(3.0) * tau**2) * np.asarray(
                self.amplitude)
        return s

    def describe(self) -> dict[str, Any]:
        return {"type": self.kind, "seed": self.seed, "bandwidth": self.bandwidth,
                "amplitude": list(self.amplitude), "offset": list(self.offset),
                "n_harmonics": self.n_harmonics, "ramp_time": self.ramp_time}


@dataclass(frozen=True, init=False, eq=False)
class Quintic(Reference):
    """Minimum-jerk point-to-point move from ``q0`` to ``q1`` over ``duration`` T from ``start``.

    With Δ = q1 − q0 and s = (t − start)/T clipped to [0, 1]:

        q_d   = q0 + Δ (10s³ − 15s⁴ + 6s⁵)
        q̇_d   = Δ/T  · 30 s² (1 − s)²
        q̈_d   = Δ/T² · 60 s (1 − s)(1 − 2s)

    so velocity and acceleration are zero at both ends and the move is held (q0 before, q1
    after). Peak velocity 15Δ/(8T) at mid-move, peak |acceleration| 10|Δ|/(√3 T²). This is the
    minimum-jerk profile of T. Flash and N. Hogan, J. Neurosci. 5(7):1688–1703, 1985.
    """

    q0: Triple
    q1: Triple
    duration: float
    t_start: float
    kind = "quintic"

    def __init__(self, q0: ArrayLike, q1: ArrayLike, duration: float,
                 start: float = 0.0) -> None:
        object.__setattr__(self, "q0", _per_joint("q0", q0))
        object.__setattr__(self, "q1", _per_joint("q1", q1))
        object.__setattr__(self, "duration", validation.positive("duration", duration))
        object.__setattr__(self, "t_start", validation.finite("start", start))

    def _evaluate(self, t: FloatArray) -> Trajectory:
        T = self.duration
        s = np.clip((t - self.t_start) / T, 0.0, 1.0)[:, None]
        p, dp, ddp = _minimum_jerk(s)
        q0 = np.asarray(self.q0)
        delta = np.asarray(self.q1) - q0
        return q0 + delta * p, delta * dp / T, delta * ddp / T**2

    def describe(self) -> dict[str, Any]:
        return {"type": self.kind, "q0": list(self.q0), "q1": list(self.q1),
                "duration": self.duration, "start": self.t_start}


# --------------------------------------------------------------------------------------------
# interpolating references


@dataclass(frozen=True, init=False, eq=False)
class ViaPoints(Reference):
    """A smooth trajectory through via-points ``points[k]`` (rows, [rad, m, m]) at ``times[k]``.

    Per joint, the interpolant is the quintic B-spline (degree 5, knots at the via-point times)
    through every point with q̇ = q̈ = 0 at the first and last point
    (``scipy.interpolate.make_interp_spline(times, points, k=5, bc_type=…)``). It is C4 inside
    [t_0, t_m], so q̈_d is C2 (smooth, not piecewise linear as with a cubic spline). Outside, the
    end points are held with zero derivatives, which keeps q_d C2 over all t. With two points it
    is exactly the minimum-jerk ``Quintic``. Being a global interpolant, it may overshoot
    between widely uneven points; moving one point changes the whole curve a little.
    """

    points: FloatArray
    times: FloatArray
    _spline: tuple[BSpline, BSpline, BSpline] = field(repr=False)
    kind = "via-points"

    def __init__(self, points: ArrayLike, times: ArrayLike) -> None:
        tt = _times("times", times, increasing=True, min_length=2)
        pts = _joint_table("points", points, tt.size)
        zero = np.zeros(N_JOINTS)
        ends = [(1, zero), (2, zero)]
        from scipy.interpolate import make_interp_spline

        spl = make_interp_spline(tt, pts, k=5, bc_type=(ends, ends))
        object.__setattr__(self, "points", _frozen(pts))
        object.__setattr__(self, "times", _frozen(tt))
        object.__setattr__(self, "_spline", (spl, spl.derivative(1), spl.derivative(2)))

    def _evaluate(self, t: FloatArray) -> Trajectory:
        spl, dspl, ddspl = self._spline
        t0, t1 = self.times[0], self.times[-1]
        tc = np.clip(t, t0, t1)
        inside = ((t >= t0) & (t <= t1))[:, None]
        q = np.where(t[:, None] < t0, self.points[0],
                     np.where(t[:, None] > t1, self.points[-1], spl(tc)))
        return q, np.where(inside, dspl(tc), 0.0), np.where(inside, ddspl(tc), 0.0)

    def describe(self) -> dict[str, Any]:
        return {"type": self.kind, "points": self.points.tolist(), "times": self.times.tolist()}


_BC_TYPES = ("not-a-knot", "natural", "clamped")


@dataclass(frozen=True, init=False, eq=False)
class Sampled(Reference):
    """A reference interpolated from sampled arrays (e.g. a timed G-code toolpath).

    ``t`` (n,) strictly increasing [s]; ``q`` (n, 3); optional ``qd``, ``qdd`` (n, 3). Inside
    [t_0, t_end] the interpolant is one piecewise polynomial P, and the reference returns
    P, P', P'' (consistent with each other):

    * only ``q``: the C2 cubic interpolating spline of q (``scipy.interpolate.CubicSpline`` with
      end conditions ``bc_type`` ∈ {"not-a-knot", "natural", "clamped"}); q̈_d is continuous
      and piecewise linear.
    * ``q`` and ``qd``: q̈ at the samples is taken from the C2 cubic spline of ``qd`` (same
      ``bc_type``), then as below.
    * ``q``, ``qd`` and ``qdd``: the quintic Hermite interpolant matching q, q̇, q̈ at every
      sample (``scipy.interpolate.BPoly.from_derivatives``); C2, exact at the samples.

    ``qdd`` without ``qd`` is rejected. Outside [t_0, t_end] the end values are held with zero
    derivatives (so q̇_d, q̈_d jump there unless the data end at rest).
    """

    t: FloatArray
    q: FloatArray
    qd: FloatArray | None
    qdd: FloatArray | None
    bc_type: str
    _poly: tuple[PPoly | BPoly, PPoly | BPoly, PPoly | BPoly] = field(repr=False)
    kind = "sampled"

    def __init__(self, t: ArrayLike, q: ArrayLike, qd: ArrayLike | None = None,
                 qdd: ArrayLike | None = None, bc_type: str = "not-a-knot") -> None:
        tt = _times("t", t, increasing=True, min_length=2)
        qq = _joint_table("q", q, tt.size)
        if bc_type not in _BC_TYPES:
            raise ValueError(f"bc_type: must be one of {_BC_TYPES}, got {bc_type!r}")
        if qdd is not None and qd is None:
            raise ValueError("qdd: given without qd; give qd too (or neither)")
        vq = None if qd is None else _joint_table("qd", qd, tt.size)
        aq = None if qdd is None else _joint_table("qdd", qdd, tt.size)
        if bc_type == "not-a-knot" and tt.size < 4 and (vq is None or aq is None):
            # scipy's not-a-knot needs ≥ 4 points for a genuine cubic; refuse rather than degrade
            raise ValueError(f"t: bc_type 'not-a-knot' needs at least 4 samples, got {tt.size}")
        from scipy.interpolate import BPoly, CubicSpline

        poly: PPoly | BPoly
        if vq is None:
            poly = CubicSpline(tt, qq, bc_type=bc_type)
        else:
            acc = aq if aq is not None else CubicSpline(tt, vq, bc_type=bc_type)(tt, 1)
            poly = BPoly.from_derivatives(tt, np.stack([qq, vq, acc], axis=1))
        object.__setattr__(self, "t", _frozen(tt))
        object.__setattr__(self, "q", _frozen(qq))
        object.__setattr__(self, "qd", None if vq is None else _frozen(vq))
        object.__setattr__(self, "qdd", None if aq is None else _frozen(aq))
        object.__setattr__(self, "bc_type", bc_type)
        object.__setattr__(self, "_poly", (poly, poly.derivative(1), poly.derivative(2)))

    def _evaluate(self, t: FloatArray) -> Trajectory:
        p, dp, ddp = self._poly
        t0, t1 = self.t[0], self.t[-1]
        tc = np.clip(t, t0, t1)
        inside = ((t >= t0) & (t <= t1))[:, None]
        q = np.where(t[:, None] < t0, self.q[0], np.where(t[:, None] > t1, self.q[-1], p(tc)))
        return q, np.where(inside, dp(tc), 0.0), np.where(inside, ddp(tc), 0.0)

    def describe(self) -> dict[str, Any]:
        return {"type": self.kind, "t": self.t.tolist(), "q": self.q.tolist(),
                "qd": None if self.qd is None else self.qd.tolist(),
                "qdd": None if self.qdd is None else self.qdd.tolist(),
                "bc_type": self.bc_type}


# --------------------------------------------------------------------------------------------
# composition


def _segment(k: int, item: Any) -> tuple[Reference, float]:
    name = f"segments[{k}]"
    if isinstance(item, Mapping):
        unknown = set(item) - {"reference", "duration"}
        missing = {"reference", "duration"} - set(item)
        if unknown or missing:
            raise ValueError(f"{name}: expected keys 'reference' and 'duration'; "
                             f"missing {sorted(missing)}, unknown {sorted(unknown)}")
        ref, duration = item["reference"], item["duration"]
    else:
        try:
            ref, duration = item
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name}: expected a (reference, duration) pair, got {item!r}") \
                from exc
    if isinstance(ref, Mapping):
        ref = from_dict(ref)
    if not isinstance(ref, Reference):
        raise ValueError(f"{name}: reference must be a Reference or its describe() dict, "
                         f"got {type(ref).__name__}")
    return ref, validation.positive(f"{name} duration", duration)


@dataclass(frozen=True, init=False, eq=False)
class Piecewise(Reference):
    """References played one after another: segment k runs on [T_k, T_k + d_k) in local time.

    ``segments`` is a sequence of (reference, duration d_k > 0) pairs (or mappings
    {"reference": …, "duration": …}, where the reference may be a describe() dict). With
    T_0 = 0 and T_{k+1} = T_k + d_k, q_d(t) = q_d^{(k)}(t − T_k) for t ∈ [T_k, T_{k+1}).
    Before 0 the first segment is evaluated at its (negative) local time; from the total
    duration on, the last segment continues in its own local time (e.g. a ``Quintic`` holds).

    Continuity across a junction is the caller's business: chain segments from each other's end
    states (e.g. ``Quintic`` moves whose q0 is the previous q1 and whose moves finish within d_k).
    """

    segments: tuple[tuple[Reference, float], ...]
    kind = "piecewise"

    def __init__(self, segments: Sequence[Any]) -> None:
        if isinstance(segments, str | bytes | Mapping) or not isinstance(segments, Sequence):
            raise ValueError(f"segments: expected a sequence of (reference, duration) pairs, "
                             f"got {type(segments).__name__}")
        if len(segments) == 0:
            raise ValueError("segments: needs at least one (reference, duration) pair")
        object.__setattr__(self, "segments",
                           tuple(_segment(k, item) for k, item in enumerate(segments)))

    @property
    def boundaries(self) -> FloatArray:
        """Segment start times T_0 = 0, …, T_{K-1}, and the total duration T_K [s]."""
        return np.concatenate([[0.0], np.cumsum([d for _, d in self.segments])])

    @property
    def duration(self) -> float:
        return float(self.boundaries[-1])

    def _evaluate(self, t: FloatArray) -> Trajectory:
        bounds = self.boundaries
        index = np.clip(np.searchsorted(bounds, t, side="right") - 1, 0, len(self.segments) - 1)
        q, qd, qdd = _zeros(t.size), _zeros(t.size), _zeros(t.size)
        for k, (ref, _) in enumerate(self.segments):
            mask = index == k
            if np.any(mask):
                q[mask], qd[mask], qdd[mask] = ref.sample(t[mask] - bounds[k])
        return q, qd, qdd

    def describe(self) -> dict[str, Any]:
        return {"type": self.kind,
                "segments": [{"reference": ref.describe(), "duration": d}
                             for ref, d in self.segments]}


# --------------------------------------------------------------------------------------------
# sampling on the simulator's grid


def sample_on_grid(ref: Reference, duration: float,
                   dt: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Sample ``ref`` at t_k = k·dt, k = 0..n, n = round(duration/dt).

    Returns (t, q_d, q̇_d, q̈_d), t of shape (n + 1,), the others (n + 1, 3). ``duration`` must be
    a positive multiple of ``dt`` > 0 to 1e-9 relative, |n·dt − duration| ≤ 1e-9·duration.
    """
    if not isinstance(ref, Reference):
        raise ValueError(f"ref: expected a Reference, got {type(ref).__name__}")
    dt = validation.positive("dt", dt)
    duration = validation.positive("duration", duration)
    n = round(duration / dt)
    if n < 1 or abs(n * dt - duration) > 1e-9 * duration:
        raise ValueError(f"duration: must be a whole multiple of dt = {dt} (to 1e-9 relative), "
                         f"got {duration} = {duration / dt} dt")
    t = np.arange(n + 1, dtype=np.float64) * dt
    q, qd, qdd = ref.sample(t)
    return t, q, qd, qdd


# --------------------------------------------------------------------------------------------
# registry


_REGISTRY: dict[str, type[Reference]] = {
    cls.kind: cls
    for cls in (Constant, Sinusoid, Uncertain, Quintic, ViaPoints, Piecewise, Sampled)
}


def kinds() -> tuple[str, ...]:
    """The registered reference kinds."""
    return tuple(_REGISTRY)


def _lookup(kind: Any) -> type[Reference]:
    if not isinstance(kind, str) or kind not in _REGISTRY:
        raise ValueError(f"kind: unknown reference kind {kind!r}; known: {sorted(_REGISTRY)}")
    return _REGISTRY[kind]


def _check_params(kind: str, init: Callable[..., None], params: Mapping[str, Any]) -> None:
    signature = inspect.signature(init)
    names = [p for p in signature.parameters if p != "self"]
    unknown = sorted(set(params) - set(names))
    missing = sorted(p for p in names if p not in params
                     and signature.parameters[p].default is inspect.Parameter.empty)
    if unknown:
        raise ValueError(f"{kind}: unknown parameter(s) {unknown}; accepted: {names}")
    if missing:
        raise ValueError(f"{kind}: missing parameter(s) {missing}")


def make(kind: str, **params: Any) -> Reference:
    """Build a reference by registry name, e.g. ``make("sinusoid", amplitude=1, frequency=1)``.

    Kinds: "constant", "sinusoid", "uncertain", "quintic", "via-points", "piecewise", "sampled".
    Unknown kinds and unknown or missing parameters raise ``ValueError`` naming them.
    """
    cls = _lookup(kind)
    _check_params(kind, cls.__init__, params)
    return cls(**params)


def from_dict(d: Mapping[str, Any]) -> Reference:
    """Inverse of ``Reference.describe()``: ``from_dict(ref.describe()) == ref``."""
    if not isinstance(d, Mapping):
        raise ValueError(f"d: expected a mapping with a 'type' key, got {type(d).__name__}")
    if "type" not in d:
        raise ValueError(f"d: missing key 'type' (one of {sorted(_REGISTRY)})")
    params = {k: v for k, v in d.items() if k != "type"}
    return make(d["type"], **params)
