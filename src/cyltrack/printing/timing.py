"""Timing a toolpath: a trapezoidal speed profile per segment, sampled on a uniform grid.

The tip moves along each segment i (length L_i, unit direction u_i) with a speed that
accelerates at +a_i, cruises at v̂_i and decelerates at −a_i (a triangle if the segment is too
short to reach v̂_i), between the junction speeds w_i (entry) and w_{i+1} (exit):

    v̂_i = min(F_i, v_max, V_i),   v̂_i = min(v̂_i, √((2 a_i L_i + w_i² + w_{i+1}²)/2)),

with F_i the commanded feedrate and V_i the machine's speed limit along u_i (below).

Limits. ``a_max``, ``v_max`` and ``junction_deviation`` given as arguments apply to every
segment. Left at None, the file's own machine limits (M201–M205, recorded per segment by the
reader, :class:`~cyltrack.printing.gcode.MachineLimits`) are used where it states them, as
Marlin applies them (``file_limits=False`` ignores them):

* a_i = min(M204's acceleration for the move — P for a working move, T for travel — else
  ``DEFAULT_A_MAX``, and M201's per-axis limits A_j / |u_ij|);
* V_i = min_j M203_j / |u_ij| (per-axis feedrate limits);
* the junction: M205 J (a junction deviation) where stated, else M205 X/Y/Z (classic jerk) where
  stated, else ``DEFAULT_JUNCTION_DEVIATION``.

The directions u_ij are in the machine's (bed) frame: a path placed in the robot frame is turned
back by its ``rotation`` first. The E axis is not limited here (E-only moves are timed by the
reader as dwell at their point).

Junction speeds (a look-ahead planner in the manner of grbl and Marlin):

* w_0 = w_N = 0 (start and end at rest), and w_k = 0 at a point with a dwell (G4, an E-only move:
  the tip stops there for ``path.dwell[k]`` s);
* interior vertex k between segments k−1 and k, w_k ≤ min(v̂_{k−1}, v̂_k) and

  - the *junction deviation* limit of grbl (S. Jeon, "Improving grbl: cornering algorithm",
    2011; grbl's planner.c): with α the interior angle between −u_{k−1} and u_k and s = sin(α/2),
    w_k² ≤ a δ s / (1 − s), a = min(a_{k−1}, a_k), the speed at which a circle of radius
    δ s/(1 − s), tangent to both segments and deviating δ from the vertex, is taken at
    centripetal acceleration a. Straight on (s = 1) gives no limit; a reversal (s = 0) a stop.
    δ = 0 makes the tip stop at every vertex that is not collinear (|sin| of the deflection
    < 1e-9);
  - or *classic jerk* (Marlin 1.x and Prusa firmware's M205 X Y Z: the largest velocity change
    an axis may take at once): w_k ≤ min_j J_j / |u_{k,j} − u_{k−1,j}|, the speed at which no
    axis's velocity jumps by more than its J_j (the firmware's rule with equal speeds on both
    sides of the vertex, the planner's case);
* a backward pass w_k ≤ √(w_{k+1}² + 2 a_k L_k) and a forward pass w_{k+1} ≤ √(w_k² + 2 a_k L_k)
  make every segment's entry and exit reachable within ±a_k.

Guarantees: the speed never exceeds the segment's cap v̂_i; the tangential acceleration is within
±a_i on segment i; the tip reaches vertex k at ``vertex_times[k]`` exactly, in order, and leaves
it ``dwell[k]`` s later. At a corner taken at w_k > 0 the velocity *direction* jumps, so the
Cartesian acceleration there is an impulse (the firmware behaviour the planner imitates); with
δ = 0 the motion is C¹ and |p̈| ≤ a everywhere. No jerk limit (S-curve) is applied along a
segment.

Sampling: t_j = j·dt for j = 0 … ⌈T/dt⌉ (the last sample holds the end point at rest), at most
``max_samples`` of them; a ``window`` (t0, t1) keeps only the grid times in it, so a long file's
profile (cheap, per segment) can be sampled over a few seconds. The position, velocity and
acceleration at a sample are the profile's closed forms, not finite differences.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, overload

import numpy as np
from numpy.typing import ArrayLike

from cyltrack import validation as v
from cyltrack.model.params import ArmParameters
from cyltrack.printing.gcode import BoolArray, IntArray, Toolpath, _frozen
from cyltrack.printing.placement import check_path_reachable
from cyltrack.validation import FloatArray

_COLLINEAR = 1e-9
#: m/s², the acceleration where neither the caller nor the file gives one: a round value in the
#: range printers use (M204 0.5-3 m/s²) and that the default arm follows within micrometres on
#: the test parts (tests/test_printing_track.py)
DEFAULT_A_MAX = 1.0
#: m, grbl's default junction deviation ($11 = 0.010 mm)
DEFAULT_JUNCTION_DEVIATION = 1e-5
#: samples of one timed path: a run's periods (``cyltrack.validation.LIMITS["steps"]``, 2.8 h at
#: 1 ms); a longer plan must be cut by layers, moves or a window
MAX_SAMPLES = int(v.LIMITS["steps"].value)


@dataclass(frozen=True)
class Limits:
    """The per-segment limits a plan used (:func:`segment_limits`): acceleration ``accel``
    (N-1,) m/s², speed cap ``cruise`` (N-1,) m/s (feedrate included), and per interior vertex
    ``junction`` (N,) the junction speed cap before the look-ahead passes (inf: none)."""

    accel: FloatArray
    cruise: FloatArray
    junction: FloatArray
    source: str  # what set the acceleration: "argument", "file", "default" or "file+default"


def _bed_directions(path: Toolpath, u: FloatArray) -> FloatArray:
    """Unit directions turned back into the machine's frame (undoing the placement's R_z)."""
    if path.rotation == 0.0:
        return u
    c, s = math.cos(path.rotation), math.sin(path.rotation)
    return np.column_stack((c * u[:, 0] + s * u[:, 1], -s * u[:, 0] + c * u[:, 1], u[:, 2]))


def segment_limits(path: Toolpath, *, a_max: float | None = None, v_max: float | None = None,
                   junction_deviation: float | None = None,
                   file_limits: bool = True) -> Limits:
    """The acceleration, speed cap and junction cap of every segment and vertex of ``path``
    (module docstring)."""
    a_arg = None if a_max is None else v.positive("a_max", a_max)
    v_arg = None if v_max is None else v.positive("v_max", v_max)
    dev_arg = (None if junction_deviation is None
               else v.nonnegative("junction_deviation", junction_deviation))
    d = np.diff(path.points, axis=0)
    L = np.linalg.norm(d, axis=1)
    if np.any(L <= 0.0):
        i = int(np.flatnonzero(L <= 0.0)[0])
        raise ValueError(f"path: segment {i} (line {path.segment_line[i]}) has zero length")
    u = d / L[:, None]
    ub = _bed_directions(path, u)
    n = L.size
    table = path.report.machine_limits if file_limits else ()
    assert path.limit_set is not None
    ids = path.limit_set if table else np.full(n, -1, dtype=np.int64)
    accel = np.empty(n)
    cruise = path.feedrate.copy()
    if v_arg is not None:
        cruise = np.minimum(cruise, v_arg)
    used_file = used_default = False
    for i in range(n):
        lim = table[ids[i]] if ids[i] >= 0 else None
        if a_arg is not None:
            accel[i] = a_arg
        else:
            m204 = math.nan if lim is None else (lim.print_accel if path.extruding[i]
                                                 else lim.travel_accel)
            if math.isfinite(m204):
                used_file = True
            else:
                m204 = DEFAULT_A_MAX
                used_default = True
            a_i = m204
            if lim is not None:
                a201 = lim.segment_accel(ub[i], bool(path.extruding[i]))
                if a201 < a_i:
                    a_i, used_file = a201, True
            accel[i] = a_i
        if lim is not None and v_arg is None:
            cruise[i] = min(cruise[i], lim.segment_speed(ub[i]))
    junction = np.zeros(n + 1)
    if n > 1:
        cos_defl = np.clip(np.einsum("ij,ij->i", u[:-1], u[1:]), -1.0, 1.0)
        sin_defl = np.linalg.norm(np.cross(u[:-1], u[1:]), axis=1)
        straight = (cos_defl > 0.0) & (sin_defl < _COLLINEAR)
        a_j = np.minimum(accel[:-1], accel[1:])
        s = np.sqrt(0.5 * (1.0 + cos_defl))  # sin(α/2), α = π − deflection
        dev = np.full(n - 1, DEFAULT_JUNCTION_DEVIATION if dev_arg is None else dev_arg)
        jerk = np.full((n - 1, 3), np.nan)
        if dev_arg is None:
            for k in range(1, n):
                lim = table[ids[k]] if ids[k] >= 0 else None
                if lim is None:
                    continue
                if math.isfinite(lim.junction_deviation):
                    dev[k - 1] = lim.junction_deviation
                elif math.isfinite(lim.jerk[0]) or math.isfinite(lim.jerk[1]):
                    jerk[k - 1] = lim.jerk[:3]
                    dev[k - 1] = math.nan
        with np.errstate(divide="ignore", invalid="ignore"):
            lim_dev = np.sqrt(a_j * dev * s / np.maximum(1.0 - s, 0.0))
            lim_dev = np.where(dev > 0.0, lim_dev, 0.0)
            du = np.abs(ub[1:] - ub[:-1])
            per_axis = np.where((du > 1e-12) & np.isfinite(jerk), jerk / du, np.inf)
            lim_jerk = per_axis.min(axis=1)
        lim = np.where(np.isnan(dev), lim_jerk, lim_dev)
        lim[straight] = np.inf
        junction[1:-1] = np.minimum(np.minimum(cruise[:-1], cruise[1:]), lim)
    assert path.dwell is not None
    junction[path.dwell > 0.0] = 0.0
    junction[0] = junction[-1] = 0.0
    source = ("argument" if a_arg is not None else
              "file+default" if used_file and used_default else
              "file" if used_file else "default")
    return Limits(accel, cruise, junction, source)


@dataclass(frozen=True)
class Profile:
    """The per-segment trapezoids: the tip's arc length, speed and acceleration at any time.

    Per segment i: entry/exit speeds ``w[i]``, ``w[i+1]``, peak speed ``v_peak[i]``, phase
    durations ``t_acc``, ``t_cruise``, ``t_dec``, acceleration ``accel[i]``; per vertex k the
    time ``vertex_times[k]`` the tip reaches it and the ``dwell[k]`` it waits there (segment k
    starts at ``vertex_times[k] + dwell[k]``).
    """

    points: FloatArray
    direction: FloatArray
    length: FloatArray
    w: FloatArray
    v_peak: FloatArray
    t_acc: FloatArray
    t_cruise: FloatArray
    t_dec: FloatArray
    vertex_times: FloatArray
    accel: FloatArray
    dwell: FloatArray
    limits: Limits

    @property
    def a_max(self) -> float:
        """The largest acceleration any segment uses, m/s²."""
        return float(self.accel.max())

    @property
    def start_times(self) -> FloatArray:
        """When the tip leaves each segment's start, ``vertex_times[:-1] + dwell[:-1]``."""
        return np.asarray(self.vertex_times[:-1] + self.dwell[:-1])

    @property
    def duration(self) -> float:
        """Until the end point is reached and its dwell is over, s."""
        return float(self.vertex_times[-1] + self.dwell[-1])

    def evaluate(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, IntArray]:
        """Position (K, 3), velocity (K, 3), tangential acceleration (K, 3) and segment index
        at times ``t`` (K,); before the first segment starts, the start at rest; while the tip
        waits at a vertex, there at rest (the segment index is the one that reached it); after
        the end, the end at rest."""
        tt = np.atleast_1d(np.asarray(t, dtype=np.float64))
        n = self.length.size
        t_start = self.start_times
        seg = np.clip(np.searchsorted(t_start, tt, side="right") - 1, 0, n - 1)
        tau = np.clip(tt - t_start[seg], 0.0, None)
        a = self.accel[seg]
        w0, vp = self.w[seg], self.v_peak[seg]
        ta, tc, td = self.t_acc[seg], self.t_cruise[seg], self.t_dec[seg]
        d_acc = (vp * vp - w0 * w0) / (2.0 * a)
        t1 = np.minimum(tau, ta)
        t2 = np.clip(tau - ta, 0.0, tc)
        t3 = np.clip(tau - ta - tc, 0.0, td)
        s = w0 * t1 + 0.5 * a * t1 * t1
        s = np.where(tau > ta, d_acc + vp * t2, s)
        s = np.where(tau > ta + tc, d_acc + vp * tc + vp * t3 - 0.5 * a * t3 * t3, s)
        speed = np.where(tau < ta, w0 + a * t1, np.where(tau < ta + tc, vp, vp - a * t3))
        acc = np.where(tau < ta, a, np.where(tau < ta + tc, 0.0, -a))
        done = tau >= ta + tc + td
        before = tt < t_start[0]
        s = np.clip(s, 0.0, self.length[seg])
        s = np.where(done, self.length[seg], s)
        s = np.where(before, 0.0, s)
        speed = np.where(done | before, np.where(done, self.w[seg + 1], 0.0), speed)
        acc = np.where(done | before, 0.0, acc)
        at_end = tt >= self.vertex_times[-1]
        speed = np.where(at_end, 0.0, speed)
        acc = np.where(at_end, 0.0, acc)
        u = self.direction[seg]
        p = self.points[seg] + s[:, None] * u
        return p, speed[:, None] * u, acc[:, None] * u, seg


def plan(path: Toolpath, *, a_max: float | None = None, v_max: float | None = None,
         junction_deviation: float | None = None, file_limits: bool = True) -> Profile:
    """The :class:`Profile` of ``path`` (module docstring): a_max in m/s², v_max in m/s,
    junction_deviation δ in m; each None: the file's limits where it states them
    (``file_limits``), else ``DEFAULT_A_MAX``, no speed limit beyond the feedrates, and
    ``DEFAULT_JUNCTION_DEVIATION`` (grbl's 0.01 mm)."""
    if path.n_segments < 1:
        raise ValueError("path: needs at least one segment to time")
    lim = segment_limits(path, a_max=a_max, v_max=v_max,
                         junction_deviation=junction_deviation, file_limits=file_limits)
    d = np.diff(path.points, axis=0)
    L = np.linalg.norm(d, axis=1)
    a = lim.accel
    vc = lim.cruise
    w = lim.junction.copy()
    n = L.size
    for k in range(n - 1, -1, -1):  # backward: able to slow down to w[k+1]
        w[k] = min(w[k], math.sqrt(w[k + 1] ** 2 + 2.0 * a[k] * L[k]))
    for k in range(n):  # forward: able to speed up to w[k+1]
        w[k + 1] = min(w[k + 1], math.sqrt(w[k] ** 2 + 2.0 * a[k] * L[k]))
    w0, w1 = w[:-1], w[1:]
    vp = np.minimum(vc, np.sqrt(0.5 * (2.0 * a * L + w0 * w0 + w1 * w1)))
    vp = np.maximum(vp, np.maximum(w0, w1))  # round-off only
    d_acc = (vp * vp - w0 * w0) / (2.0 * a)
    d_dec = (vp * vp - w1 * w1) / (2.0 * a)
    t_acc = (vp - w0) / a
    t_dec = (vp - w1) / a
    t_cruise = np.maximum(L - d_acc - d_dec, 0.0) / vp
    assert path.dwell is not None
    dwell = np.asarray(path.dwell, dtype=np.float64)
    moving = t_acc + t_cruise + t_dec
    vt = np.concatenate(([0.0], np.cumsum(dwell[:-1] + moving)))
    return Profile(path.points, d / L[:, None], L, w, vp, t_acc, t_cruise, t_dec, vt, a,
                   dwell, lim)


@dataclass(frozen=True)
class TimedPath:
    """A toolpath sampled in time: K samples on a uniform grid of step ``dt``.

    ``t`` (K,) s; ``p``, ``v``, ``a`` (K, 3) tip position (m), velocity (m/s), tangential
    acceleration (m/s²) in the path's frame; ``extruding``, ``layer``, ``line``, ``segment`` (K,)
    of the segment being traversed; ``profile`` the plan; ``path`` the timed Toolpath.
    """

    t: FloatArray
    p: FloatArray
    v: FloatArray
    a: FloatArray
    extruding: BoolArray
    layer: IntArray
    line: IntArray
    segment: IntArray
    dt: float
    profile: Profile
    path: Toolpath

    @property
    def duration(self) -> float:
        """Duration of the whole plan (not only of the sampled window), s."""
        return self.profile.duration

    @property
    def vertex_times(self) -> FloatArray:
        return self.profile.vertex_times

    @property
    def speed(self) -> FloatArray:
        return np.asarray(np.linalg.norm(self.v, axis=1))

    def window(self, t0: float, t1: float) -> TimedPath:
        """The samples with t0 ≤ t ≤ t1."""
        lo, hi = v.finite("t0", t0), v.finite("t1", t1)
        keep = (self.t >= lo) & (self.t <= hi)
        if not keep.any():
            raise ValueError(f"t0, t1: window [{lo}, {hi}] holds no sample of "
                             f"[{self.t[0]}, {self.t[-1]}]")
        return _sampled(self.profile, self.path, self.t[keep], self.dt)


def _sampled(prof: Profile, path: Toolpath, t: FloatArray, dt: float) -> TimedPath:
    p, vel, acc, seg = prof.evaluate(t)
    return TimedPath(_frozen(t), _frozen(p), _frozen(vel), _frozen(acc),
                     _frozen(path.extruding[seg]), _frozen(path.layer[seg + 1]),
                     _frozen(path.line[seg + 1]), _frozen(seg.astype(np.int64)), dt, prof, path)


def time_parameterise(path: Toolpath, *, a_max: float | None = None,
                      v_max: float | None = None, junction_deviation: float | None = None,
                      file_limits: bool = True, dt: float = 1e-3,
                      window: tuple[float, float] | None = None,
                      max_samples: int = MAX_SAMPLES) -> TimedPath:
    """Plan (:func:`plan`) and sample ``path`` every ``dt`` s (default 1 ms), optionally only in
    ``window`` = (t0, t1) s. Units: a_max m/s², v_max m/s, junction_deviation m (None: the
    file's limits, else the defaults; :func:`plan`). More than ``max_samples`` samples is an
    error naming the plan's duration."""
    step = v.positive("dt", dt)
    prof = plan(path, a_max=a_max, v_max=v_max, junction_deviation=junction_deviation,
                file_limits=file_limits)
    k_end = math.ceil(prof.duration / step - 1e-9)
    k0, k1 = 0, k_end
    if window is not None:
        t0, t1 = v.finite("window[0]", window[0]), v.finite("window[1]", window[1])
        if t1 < t0:
            raise ValueError(f"window: needs t0 <= t1, got {window}")
        k0, k1 = max(0, math.ceil(t0 / step - 1e-9)), min(k_end, math.floor(t1 / step + 1e-9))
        if k1 < k0:
            raise ValueError(f"window: {window} s holds no sample of [0, {k_end * step}] s")
    if k1 - k0 + 1 > max_samples:
        raise ValueError(f"path: its plan lasts {prof.duration:.6g} s, {k1 - k0 + 1} samples at "
                         f"dt = {step:g} s, more than the limit of {max_samples}; select fewer "
                         "layers or moves, or a time window")
    t = np.arange(k0, k1 + 1, dtype=np.float64) * step
    return _sampled(prof, path, t, step)


@overload
def joint_reference(timed: TimedPath, params: ArmParameters | None = ..., *,
                    derivatives: Literal[False] = ...,
                    check: bool = ...) -> tuple[FloatArray, FloatArray]: ...


@overload
def joint_reference(timed: TimedPath, params: ArmParameters | None = ..., *,
                    derivatives: Literal[True], check: bool = ...,
                    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]: ...


def joint_reference(timed: TimedPath, params: ArmParameters | None = None, *,
                    derivatives: bool = False, check: bool = True,
                    ) -> tuple[FloatArray, ...]:
    """(t, q_d) with q_d = (θ1, q2, q3) (K, 3) by inverse kinematics of the samples, θ1
    unwrapped; ready for ``cyltrack.reference.Sampled(t, q)``. The samples must be in the robot
    frame (``place`` the path first). With ``check``, the first sample outside the joint limits
    raises :class:`~cyltrack.printing.placement.UnreachablePathError` naming its G-code line.

    With ``derivatives=True`` also q̇_d and q̈_d from the profile's exact ṗ, p̈ (tangential;
    see the module note on corners): with r = √(x² + y²),

        θ̇ = (x ẏ − y ẋ)/r²,          ṙ = (x ẋ + y ẏ)/r,          ż = ż,
        θ̈ = (x ÿ − y ẍ)/r² − 2 ṙ θ̇ / r,   r̈ = (ẋ² + ẏ² + x ẍ + y ÿ)/r − ṙ²/r.
    """
    if timed.path.frame != "robot":
        raise ValueError("timed: the path is in the bed frame; place() it in the robot frame "
                         "before computing a joint reference")
    if check:
        q = check_path_reachable(timed.p, timed.line, params, source=timed.path.report.source,
                                 times=timed.t)
    else:
        from cyltrack.model.kinematics import inverse_kinematics
        q = inverse_kinematics(timed.p, unwrap=True)
    t = np.array(timed.t)
    if not derivatives:
        return t, q
    x, y = timed.p[:, 0], timed.p[:, 1]
    xd, yd, zd = timed.v[:, 0], timed.v[:, 1], timed.v[:, 2]
    xdd, ydd, zdd = timed.a[:, 0], timed.a[:, 1], timed.a[:, 2]
    r = np.hypot(x, y)
    if np.any(r == 0.0):
        raise ValueError("timed: a sample lies on the arm's axis (r = 0), where θ̇ is undefined")
    th_d = (x * yd - y * xd) / r**2
    r_d = (x * xd + y * yd) / r
    th_dd = (x * ydd - y * xdd) / r**2 - 2.0 * r_d * th_d / r
    r_dd = (xd**2 + yd**2 + x * xdd + y * ydd) / r - r_d**2 / r
    qd = np.column_stack((th_d, zd, r_d))
    qdd = np.column_stack((th_dd, zdd, r_dd))
    return t, q, qd, qdd
