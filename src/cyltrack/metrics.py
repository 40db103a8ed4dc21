"""Performance metrics of a sampled run: pure functions of arrays.

This is the analysis layer: every function takes a time grid and signals and knows nothing of how
they were produced (controller, simulator, file).

Conventions
-----------
- ``t`` has shape ``(N,)``, strictly increasing, in seconds. Simulation grids are uniform; only
  :func:`chattering_hf_share` *requires* uniformity (its estimator is an FFT).
- A signal has shape ``(N, C)`` (``C`` channels, the last axis; for the arm C = 3 joints
  θ1, q2, q3) or ``(N,)`` for a single channel. Every metric reduces along axis 0 and returns a
  float64 ndarray of shape ``(C,)`` for an ``(N, C)`` input and of shape ``()`` (a 0-d array) for
  an ``(N,)`` input.
- Per-channel parameters (``y_final``, ``y_initial``, ``tau_max``, ``atol``) are a scalar or a
  length-``C`` vector.
- ``window=(t_start, t_end)`` (seconds, inclusive, ``None`` = the whole run) keeps the samples with
  ``t_start <= t_k <= t_end``; both ends are widened by 1e-6 of the smallest grid step so that a
  bound written as a decimal (0.5) still catches the grid point computed as 0.5000000000000001.
  The window must hold at least 2 samples. Inside the window, times are measured from the first
  sample kept, ``t0`` (so ITAE, settling time and rise time of a disturbance window starting at
  0.5 s are the *recovery* times after 0.5 s; for a run whose grid starts at 0 and a window that
  starts there, they equal the times on the run's clock, as MATLAB ``stepinfo`` and
  python-control ``step_info`` report them for a step applied at t = 0).
- The tracking error is ``e = q_d - q``; ``tau`` is the applied torque/force.
- Any non-finite sample (NaN, ±inf) in an input is an error naming the argument: a diverged run is
  flagged by the simulator, never averaged here.

Step-response metrics (after MATLAB ``stepinfo`` R2021b and later, and python-control
``step_info``; both define them relative to the step ``Δ = y_final - y_initial``):

- settling time: the first time after which ``|y - y_final| <= band·|Δ|`` holds at every later
  sample of the window (``SettlingTimeThreshold`` = ``band`` = 0.02). The instant of entering the
  band is interpolated linearly between the last sample outside and the first one inside. NaN if
  the last sample of the window is outside the band (it never settles within the window). For a
  zero step (Δ = 0) the band is taken relative to ``|y_final|`` instead (the pre-R2021b MATLAB
  wording, "within 2 % of y_final"); an absolute floor ``atol`` can be given, so the band is
  ``max(band·S, atol)`` with ``S = |Δ|`` (or ``|y_final|`` when Δ = 0). A band of width zero is
  well defined: the signal must equal ``y_final`` exactly from some sample on.
- overshoot: ``100·max(0, max_k σ(y_k − y_final)) / |Δ|`` percent with ``σ = sign(Δ)``, i.e. the
  largest excursion beyond the final value in the direction of the step; 0 if none; NaN for Δ = 0.
- rise time: the time from first reaching ``y_initial + r_lo·Δ`` to first reaching
  ``y_initial + r_hi·Δ`` (``RiseTimeLimits`` = (0.1, 0.9)), each crossing interpolated linearly;
  NaN if the upper level is never reached in the window or Δ = 0.

Trapezoidal integration (the formula of ``scipy.integrate.trapezoid``) is used for every integral.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
Window = tuple[float, float] | Sequence[float] | None

__all__ = [
    "METRIC_NAMES",
    "UNITS",
    "chattering",
    "chattering_hf_share",
    "control_energy",
    "iae",
    "ise",
    "itae",
    "limit_depth",
    "limit_excursion",
    "limit_fraction",
    "mae",
    "max_abs_error",
    "overshoot",
    "peak_tau",
    "rise_time",
    "rms_tau",
    "rmse",
    "saturation_fraction",
    "settling_time",
    "steady_state_error",
    "summary",
    "window_mask",
]

METRIC_NAMES: Final[tuple[str, ...]] = (
    "rmse",
    "mae",
    "max_abs_error",
    "iae",
    "ise",
    "itae",
    "settling_time",
    "overshoot",
    "rise_time",
    "steady_state_error",
    "control_energy",
    "rms_tau",
    "peak_tau",
    "chattering",
    "saturation_fraction",
    "limit_depth",
    "limit_fraction",
)
"""The keys of :func:`summary`, in order."""

UNITS: Final[dict[str, str]] = {
    "rmse": "rad, m, m",
    "mae": "rad, m, m",
    "max_abs_error": "rad, m, m",
    "iae": "rad·s, m·s, m·s",
    "ise": "rad²·s, m²·s, m²·s",
    "itae": "rad·s², m·s², m·s²",
    "settling_time": "s",
    "overshoot": "%",
    "rise_time": "s",
    "steady_state_error": "rad, m, m",
    "control_energy": "N²·m²·s, N²·s, N²·s",
    "rms_tau": "N·m, N, N",
    "peak_tau": "N·m, N, N",
    "chattering": "N·m/s, N/s, N/s",
    "saturation_fraction": "1",
    "limit_depth": "rad, m, m",
    "limit_fraction": "1",
}
"""SI unit of each metric of :func:`summary`. Where the joints differ (θ1 in rad and N·m; q2, q3 in
m and N) the string lists joints 1, 2, 3 separated by ", "; otherwise it is one unit for all."""

# Relative widening of the window bounds, in units of the smallest grid step.
_WINDOW_SLACK: Final = 1e-6
# Relative spread of grid steps accepted as "uniform" by the FFT estimator.
_UNIFORM_RTOL: Final = 1e-6
# saturation_fraction's default relative tolerance (and summary's).
_SATURATION_TOL: Final = 1e-9


# --------------------------------------------------------------------------------------------
# validation and windowing
# --------------------------------------------------------------------------------------------


def trapezoid(y: FloatArray, x: FloatArray, axis: int = 0) -> FloatArray:
    """∫ y dx by the trapezoidal rule along ``axis`` (axis 0 here), the expression
    ``scipy.integrate.trapezoid`` evaluates; written out so that importing the metrics does not
    import scipy.integrate (~0.2 s)."""
    d = np.diff(x)
    shape = [1] * y.ndim
    shape[axis] = d.shape[0]
    if axis == 0 and y.ndim == 2:
        return _trapezoid_terms(y, d).sum(axis=0)
    return (d.reshape(shape) * (y[1:] + y[:-1]) / 2.0).sum(axis=axis)


def _trapezoid_terms(y: FloatArray, d: FloatArray) -> FloatArray:
    """The trapezoidal rule's terms along axis 0, dx_k (y_k+1 + y_k) / 2: (n − 1, C)."""
    return d[:, None] * (y[1:] + y[:-1]) / 2.0


def _column_sums(*parts: FloatArray) -> list[FloatArray]:
    """``part.sum(axis=0)`` of each (n, C_i) part, by one reduction of them side by side.

    numpy adds the rows of an axis-0 reduction in order, one accumulator per column, whatever
    the width, so each part's sums are those of its own call bit for bit; but it adds an
    (n, 3) array three values at a time, and one pass over the parts side by side takes half
    the time of a pass each."""
    total = np.sum(np.concatenate(parts, axis=1), axis=0)
    return np.split(total, np.cumsum([p.shape[1] for p in parts])[:-1])


def _time_grid(t: ArrayLike) -> FloatArray:
    try:
        arr = np.asarray(t, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"t: expected a 1-D array of real numbers, got {t!r}") from exc
    if arr.ndim != 1:
        raise ValueError(f"t: expected shape (N,), got shape {arr.shape}")
    if arr.size < 2:
        raise ValueError(f"t: need at least 2 samples, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        k = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise ValueError(f"t: must be finite, t[{k}] = {arr[k]}")
    steps = np.diff(arr)
    if np.any(steps <= 0.0):
        k = int(np.flatnonzero(steps <= 0.0)[0])
        raise ValueError(
            f"t: must be strictly increasing, t[{k}] = {arr[k]!r} >= t[{k + 1}] = {arr[k + 1]!r}"
        )
    return arr


def _signal(name: str, value: ArrayLike, n: int) -> tuple[FloatArray, bool]:
    """``value`` as an ``(n, C)`` float array; the flag says whether it was 1-D."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected an array of real numbers, got {value!r}") from exc
    if arr.ndim not in (1, 2):
        raise ValueError(f"{name}: expected shape (N,) or (N, C), got shape {arr.shape}")
    if arr.shape[0] != n:
        raise ValueError(
            f"{name}: expected len(t) = {n} samples along axis 0, got shape {arr.shape}"
        )
    if arr.ndim == 2 and arr.shape[1] == 0:
        raise ValueError(f"{name}: expected at least one channel, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise ValueError(
            f"{name}: must be finite (a diverged run is flagged upstream), "
            f"{name}[{', '.join(map(str, idx))}] = {arr[idx]}"
        )
    scalar = arr.ndim == 1
    return (arr[:, None] if scalar else arr), scalar


def _per_channel(name: str, value: ArrayLike, c: int) -> FloatArray:
    """A scalar or a length-``c`` vector of finite numbers, as shape ``(c,)``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a real number or {c} of them, got {value!r}") from exc
    if arr.ndim == 0:
        arr = np.full(c, float(arr))
    elif arr.shape != (c,):
        raise ValueError(f"{name}: expected a scalar or shape ({c},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: must be finite, got {arr}")
    return arr


def window_mask(t: FloatArray, window: Window) -> NDArray[np.bool_]:
    """The samples of the grid ``t`` that ``window`` keeps (module docstring: bounds widened
    by 1e-6 of the smallest step, at least 2 samples); every window of cyltrack is cut here."""
    if window is None:
        return np.ones(t.shape, dtype=bool)
    try:
        lo, hi = (float(w) for w in window)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"window: expected None or (t_start, t_end) in seconds, got {window!r}"
        ) from exc
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"window: bounds must be finite, got {window!r}")
    if not lo < hi:
        raise ValueError(f"window: need t_start < t_end, got ({lo}, {hi})")
    slack = _WINDOW_SLACK * float(np.min(np.diff(t)))
    mask = (t >= lo - slack) & (t <= hi + slack)
    count = int(np.count_nonzero(mask))
    if count < 2:
        raise ValueError(
            f"window: ({lo}, {hi}) holds {count} sample(s) of t (which spans "
            f"[{t[0]}, {t[-1]}]); need at least 2"
        )
    return mask


def _window_slice(t: FloatArray, window: Window) -> slice:
    """:func:`window_mask` as a slice: ``t`` is strictly increasing, so the samples a window
    keeps are one run of them, and slicing them is a view, not a copy."""
    kept = np.flatnonzero(window_mask(t, window))
    return slice(int(kept[0]), int(kept[-1]) + 1)


def _prepare(
    t: ArrayLike, signals: dict[str, ArrayLike], window: Window
) -> tuple[FloatArray, list[FloatArray], bool]:
    """Validate ``t`` and the signals, apply the window; all signals must have equal width."""
    tt = _time_grid(t)
    out: list[FloatArray] = []
    scalar_flags: list[bool] = []
    for name, value in signals.items():
        arr, scalar = _signal(name, value, tt.size)
        out.append(arr)
        scalar_flags.append(scalar)
    widths = {a.shape[1] for a in out}
    if len(widths) > 1 or len(set(scalar_flags)) > 1:
        shapes = ", ".join(
            f"{name} {np.shape(np.asarray(v))}" for name, v in signals.items()
        )
        raise ValueError(f"signals must have the same shape, got {shapes}")
    if window is None:  # the whole run: the arrays themselves, no masked copy
        return tt, out, scalar_flags[0]
    rows = _window_slice(tt, window)
    return tt[rows], [a[rows] for a in out], scalar_flags[0]


def _result(values: FloatArray, scalar: bool) -> FloatArray:
    arr = np.asarray(values, dtype=np.float64)
    return arr.reshape(()) if scalar else arr


def _fraction(name: str, value: float, *, closed_right: bool) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a real number, got {value!r}") from exc
    ok = 0.0 < x <= 1.0 if closed_right else 0.0 < x < 1.0
    if not ok:
        interval = "(0, 1]" if closed_right else "(0, 1)"
        raise ValueError(f"{name}: must lie in {interval}, got {x}")
    return x


# --------------------------------------------------------------------------------------------
# error metrics
# --------------------------------------------------------------------------------------------


def rmse(t: ArrayLike, e: ArrayLike, *, window: Window = None) -> FloatArray:
    """Root-mean-square error over the window's samples, ``sqrt(mean_k e_k²)`` [unit of e].

    A sample mean (the grid is uniform), not a time integral.
    """
    _, (ee,), scalar = _prepare(t, {"e": e}, window)
    return _result(_root_mean(ee**2), scalar)


def mae(t: ArrayLike, e: ArrayLike, *, window: Window = None) -> FloatArray:
    """Mean absolute error over the window's samples, ``mean_k |e_k|`` [unit of e]."""
    _, (ee,), scalar = _prepare(t, {"e": e}, window)
    return _result(_mean(np.abs(ee)), scalar)


def max_abs_error(t: ArrayLike, e: ArrayLike, *, window: Window = None) -> FloatArray:
    """Largest absolute error over the window's samples, ``max_k |e_k|`` [unit of e]."""
    _, (ee,), scalar = _prepare(t, {"e": e}, window)
    return _result(_max(np.abs(ee)), scalar)


def iae(t: ArrayLike, e: ArrayLike, *, window: Window = None) -> FloatArray:
    """Integral of absolute error, ``∫ |e| dt`` over the window (trapezoidal) [unit of e · s]."""
    tw, (ee,), scalar = _prepare(t, {"e": e}, window)
    return _result(trapezoid(np.abs(ee), tw, axis=0), scalar)


def ise(t: ArrayLike, e: ArrayLike, *, window: Window = None) -> FloatArray:
    """Integral of squared error, ``∫ e² dt`` over the window (trapezoidal) [unit of e² · s]."""
    tw, (ee,), scalar = _prepare(t, {"e": e}, window)
    return _result(trapezoid(ee**2, tw, axis=0), scalar)


def itae(t: ArrayLike, e: ArrayLike, *, window: Window = None) -> FloatArray:
    """Integral of time-weighted absolute error, ``∫ (t − t0) |e| dt`` [unit of e · s²].

    ``t0`` is the first sample of the window, so the weight counts time since the window opened
    (for a whole run that starts at 0 this is the usual ``∫ t|e| dt`` with time from the step).
    Trapezoidal rule.
    """
    tw, (ee,), scalar = _prepare(t, {"e": e}, window)
    return _result(_time_weighted(tw, np.abs(ee)), scalar)


def steady_state_error(
    t: ArrayLike, e: ArrayLike, tail: float = 0.1, *, window: Window = None
) -> FloatArray:
    """Mean ``|e|`` over the last ``tail`` fraction of the window [unit of e].

    With the window's samples spanning ``[t0, t1]``, the samples with
    ``t_k >= t1 − tail·(t1 − t0)`` are averaged (sample mean; the last sample is always included).
    ``tail`` must lie in (0, 1].
    """
    frac = _fraction("tail", tail, closed_right=True)
    tw, (ee,), scalar = _prepare(t, {"e": e}, window)
    return _result(_tail_mean(tw, np.abs(ee), frac), scalar)


# The kernels below are the metrics on validated, windowed (n, C) arrays: the public functions
# and summary() share them, so a metric of summary() is the public function's bit for bit.

def _mean(x: NDArray[np.float64] | NDArray[np.bool_]) -> FloatArray:
    return np.asarray(np.mean(x, axis=0))


def _root_mean(sq: FloatArray) -> FloatArray:
    return np.asarray(np.sqrt(np.mean(sq, axis=0)))


def _max(x: FloatArray, initial: float | None = None) -> FloatArray:
    """The column maxima of x (N, C). numpy reduces axis 0 of a C-ordered (N, 3) array three
    values at a time, ten times slower than a pass over each contiguous column. A maximum is
    exact, so the pass's order can change only the sign of a zero maximum where +0 and −0 tie:
    callers whose x can hold −0 add +0.0 to the result."""
    xt = np.ascontiguousarray(x.T)
    return np.asarray(np.max(xt, axis=1) if initial is None else
                      np.max(xt, axis=1, initial=initial))


def _time_weighted(tw: FloatArray, ab: FloatArray) -> FloatArray:
    """∫ (t − t0) x dt (trapezoidal) of ``ab`` (n, C)."""
    return trapezoid(_weighted(tw, ab), tw, axis=0)


def _weighted(tw: FloatArray, ab: FloatArray) -> FloatArray:
    return (tw - tw[0])[:, None] * ab


def _tail_mean(tw: FloatArray, ab: FloatArray, frac: float) -> FloatArray:
    """Mean of ``ab`` over the samples in the last ``frac`` of the window's span."""
    start = tw[-1] - frac * (tw[-1] - tw[0])
    slack = _WINDOW_SLACK * float(np.min(np.diff(tw)))
    keep = tw >= start - slack
    return _mean(ab[keep])


# --------------------------------------------------------------------------------------------
# step-response metrics
# --------------------------------------------------------------------------------------------


def _settle_from_deviation(tw: FloatArray, dev: FloatArray, tol: FloatArray) -> FloatArray:
    """First time (from ``tw[0]``) after which ``|dev| <= tol`` at every later sample.

    Per channel: NaN if the last sample is outside the band; 0 if every sample is inside;
    otherwise the instant the signed deviation reaches the band edge ``±tol``, linearly
    interpolated between the last sample outside (k) and the next one (k + 1, inside).
    """
    out = np.empty(dev.shape[1])
    inside = np.abs(dev) <= tol[None, :]
    for j in range(dev.shape[1]):
        if not inside[-1, j]:
            out[j] = np.nan
            continue
        outside = np.flatnonzero(~inside[:, j])
        if outside.size == 0:
            out[j] = 0.0
            continue
        k = int(outside[-1])
        d0, d1 = dev[k, j], dev[k + 1, j]
        edge = math.copysign(tol[j], d0)
        frac = (d0 - edge) / (d0 - d1)  # in (0, 1]: d0 beyond the edge, d1 inside the band
        out[j] = tw[k] + frac * (tw[k + 1] - tw[k]) - tw[0]
    return out


def _band_width(
    band: float, step: FloatArray, y_final: FloatArray, atol: FloatArray
) -> FloatArray:
    """``max(band·S, atol)`` with ``S = |step|``, or ``|y_final|`` where the step is zero."""
    scale = np.where(step != 0.0, np.abs(step), np.abs(y_final))
    return np.maximum(band * scale, atol)


def _check_atol(atol: ArrayLike, c: int) -> FloatArray:
    arr = _per_channel("atol", atol, c)
    if np.any(arr < 0.0):
        raise ValueError(f"atol: must be >= 0, got {arr}")
    return arr


def _initial(y_initial: ArrayLike | None, yw: FloatArray) -> FloatArray:
    if y_initial is None:
        return yw[0].copy()
    return _per_channel("y_initial", y_initial, yw.shape[1])


def settling_time(
    t: ArrayLike,
    y: ArrayLike,
    y_final: ArrayLike,
    y_initial: ArrayLike | None = None,
    band: float = 0.02,
    *,
    atol: ArrayLike = 0.0,
    window: Window = None,
) -> FloatArray:
    """Settling time of the response ``y`` toward ``y_final`` [s, from the window's first sample].

    The first time ``t_s`` after which ``|y − y_final| <= w`` at every later sample of the window,
    with band half-width ``w = max(band·|y_final − y_initial|, atol)`` — MATLAB ``stepinfo``'s
    ``SettlingTime`` with ``SettlingTimeThreshold = band`` (R2021b+: "the time it takes for the
    error to stay below 2 % of |y_init − y_final|"), also python-control ``step_info``. Where the
    step ``y_final − y_initial`` is exactly zero, ``|y_final|`` takes its place (the pre-R2021b
    definition, "within 2 % of y_final"); ``atol`` (scalar or per channel, ≥ 0, default 0) is an
    absolute floor for the band. A zero-width band is well defined (y must equal y_final exactly
    from some sample on) — no division occurs.

    The entry into the band is interpolated linearly between the last sample outside it and the
    next sample. Returns 0 if the response is inside the band throughout the window and NaN if
    its last sample is outside (not settled within the window). Being inside at the window's end
    is taken as "stays": the window cannot show what follows it.

    ``y_initial`` defaults to the first sample of ``y`` in the window (MATLAB assumes 0 for data).
    ``band`` must lie in (0, 1).
    """
    frac = _fraction("band", band, closed_right=False)
    tw, (yw,), scalar = _prepare(t, {"y": y}, window)
    c = yw.shape[1]
    yf = _per_channel("y_final", y_final, c)
    y0 = _initial(y_initial, yw)
    width = _band_width(frac, yf - y0, yf, _check_atol(atol, c))
    return _result(_settle_from_deviation(tw, yw - yf[None, :], width), scalar)


def overshoot(
    t: ArrayLike,
    y: ArrayLike,
    y_final: ArrayLike,
    y_initial: ArrayLike | None = None,
    *,
    window: Window = None,
) -> FloatArray:
    """Percent overshoot of ``y`` beyond ``y_final``, relative to the step [%].

    ``100 · max(0, max_k σ(y_k − y_final)) / |Δ|`` with ``Δ = y_final − y_initial`` and
    ``σ = sign(Δ)``: the largest sample beyond the final value in the direction of the step (so a
    downward step overshoots by going below ``y_final``), as MATLAB ``stepinfo`` ``Overshoot``.
    0 if the response never passes ``y_final``; NaN where Δ = 0 (a percentage of no step).
    ``y_initial`` defaults to the first sample of ``y`` in the window.
    """
    _, (yw,), scalar = _prepare(t, {"y": y}, window)
    c = yw.shape[1]
    yf = _per_channel("y_final", y_final, c)
    return _result(_overshoot(yw, yf, _initial(y_initial, yw)), scalar)


def _overshoot(yw: FloatArray, yf: FloatArray, y0: FloatArray) -> FloatArray:
    step = yf - y0
    sigma = np.sign(step)
    beyond = _max(sigma[None, :] * (yw - yf[None, :]))
    with np.errstate(divide="ignore", invalid="ignore"):
        # + 0.0: never an overshoot of −0 %
        pct = 100.0 * (np.maximum(beyond, 0.0) + 0.0) / np.abs(step)
    return np.asarray(np.where(step != 0.0, pct, np.nan))


def _first_crossing(tw: FloatArray, g: FloatArray) -> float:
    """First time ``g`` reaches 0 from below (linear interpolation); NaN if never."""
    hit = np.flatnonzero(g >= 0.0)
    if hit.size == 0:
        return math.nan
    k = int(hit[0])
    if k == 0:
        return float(tw[0])
    g0, g1 = g[k - 1], g[k]
    return float(tw[k - 1] + (-g0 / (g1 - g0)) * (tw[k] - tw[k - 1]))


def _rise_limits(rise: tuple[float, float]) -> tuple[float, float]:
    try:
        r_lo, r_hi = (float(r) for r in rise)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"rise: expected (lower, upper) fractions, got {rise!r}") from exc
    if not (0.0 <= r_lo < r_hi <= 1.0):
        raise ValueError(f"rise: need 0 <= lower < upper <= 1, got ({r_lo}, {r_hi})")
    return r_lo, r_hi


def rise_time(
    t: ArrayLike,
    y: ArrayLike,
    y_final: ArrayLike,
    y_initial: ArrayLike | None = None,
    rise: tuple[float, float] = (0.1, 0.9),
    *,
    window: Window = None,
) -> FloatArray:
    """Rise time from ``rise[0]`` to ``rise[1]`` of the way from ``y_initial`` to ``y_final`` [s].

    ``t_hi − t_lo`` where ``t_r`` is the first time ``σ(y − (y_initial + r·Δ)) >= 0``,
    ``Δ = y_final − y_initial``, ``σ = sign(Δ)`` (MATLAB ``stepinfo`` ``RiseTimeLimits``,
    python-control ``step_info``); each crossing is interpolated linearly between samples. NaN if
    the upper level is never reached within the window, or where Δ = 0. ``y_initial`` defaults
    to the first sample of ``y`` in the window; ``0 <= rise[0] < rise[1] <= 1``.
    """
    r_lo, r_hi = _rise_limits(rise)
    tw, (yw,), scalar = _prepare(t, {"y": y}, window)
    c = yw.shape[1]
    yf = _per_channel("y_final", y_final, c)
    return _result(_rise_time(tw, yw, yf, _initial(y_initial, yw), r_lo, r_hi), scalar)


def _rise_time(tw: FloatArray, yw: FloatArray, yf: FloatArray, y0: FloatArray,
               r_lo: float, r_hi: float) -> FloatArray:
    step = yf - y0
    out = np.full(yw.shape[1], np.nan)
    for j in range(yw.shape[1]):
        if step[j] == 0.0:
            continue
        sigma = math.copysign(1.0, step[j])
        t_lo = _first_crossing(tw, sigma * (yw[:, j] - (y0[j] + r_lo * step[j])))
        t_hi = _first_crossing(tw, sigma * (yw[:, j] - (y0[j] + r_hi * step[j])))
        out[j] = t_hi - t_lo
    return out


# --------------------------------------------------------------------------------------------
# effort metrics
# --------------------------------------------------------------------------------------------


def control_energy(t: ArrayLike, tau: ArrayLike, *, window: Window = None) -> FloatArray:
    """Control "energy" ``∫ τ² dt`` over the window (trapezoidal) [unit of τ² · s].

    The usual quadratic effort measure (the squared L2 norm of τ), not mechanical work.
    """
    tw, (tt,), scalar = _prepare(t, {"tau": tau}, window)
    return _result(trapezoid(tt**2, tw, axis=0), scalar)


def rms_tau(t: ArrayLike, tau: ArrayLike, *, window: Window = None) -> FloatArray:
    """RMS torque over the window's samples, ``sqrt(mean_k τ_k²)`` [unit of τ]."""
    _, (tt,), scalar = _prepare(t, {"tau": tau}, window)
    return _result(_root_mean(tt**2), scalar)


def peak_tau(t: ArrayLike, tau: ArrayLike, *, window: Window = None) -> FloatArray:
    """Peak torque over the window's samples, ``max_k |τ_k|`` [unit of τ]."""
    _, (tt,), scalar = _prepare(t, {"tau": tau}, window)
    return _result(_max(np.abs(tt)), scalar)


def chattering(t: ArrayLike, tau: ArrayLike, *, window: Window = None) -> FloatArray:
    """Total variation of τ per second, ``Σ_k |τ_{k+1} − τ_k| / (t_last − t_first)`` [τ/s].

    Over the window's samples. A square wave of amplitude A (±A) and frequency f scores 4·A·f
    (two jumps of 2A per period); a smooth τ scores its mean ``|dτ/dt|``. Depends on the sampling
    only through what the samples resolve, so compare runs on the same ``dt_control``.
    """
    tw, (tt,), scalar = _prepare(t, {"tau": tau}, window)
    return _result(_chattering(tw, tt), scalar)


def _chattering(tw: FloatArray, tt: FloatArray) -> FloatArray:
    total_variation = np.sum(_variation(tt), axis=0)
    return np.asarray(total_variation / (tw[-1] - tw[0]))


def _variation(tt: FloatArray) -> FloatArray:
    """|τ_k+1 − τ_k|: (n − 1, C)."""
    return np.abs(np.diff(tt, axis=0))


def chattering_hf_share(
    t: ArrayLike, tau: ArrayLike, f_cut: float, *, window: Window = None
) -> FloatArray:
    """Share of τ's variance at frequencies above ``f_cut`` [Hz], in [0, 1] [dimensionless].

    Estimator: the one-sided periodogram of the window's ``n`` samples after removing their mean,
    rectangular window (no taper): ``X = rfft(τ − mean τ)``, ``P_k = |X_k|²`` with bins
    ``f_k = k / (n·dt)``; the share is ``Σ_{f_k > f_cut} P_k / Σ_k P_k`` where every bin except
    DC and (for even n) Nyquist is counted twice (both signs of frequency), so the denominator is
    ``n·Σ(τ − mean τ)²`` (Parseval). A sinusoid with a whole number of periods in ``n·dt`` falls
    in a single bin; otherwise its power leaks into neighbouring bins. A channel with zero
    variance (constant τ) has share 0. Requires a uniform grid (steps equal to 1e-6 relative) and
    ``0 < f_cut < 1/(2·dt)`` (the Nyquist frequency).
    """
    tw, (tt,), scalar = _prepare(t, {"tau": tau}, window)
    steps = np.diff(tw)
    dt = float(np.mean(steps))
    if np.max(np.abs(steps - dt)) > _UNIFORM_RTOL * dt:
        raise ValueError(
            f"t: chattering_hf_share needs a uniform grid, steps range over "
            f"[{steps.min()}, {steps.max()}] s"
        )
    try:
        fc = float(f_cut)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"f_cut: expected a frequency in Hz, got {f_cut!r}") from exc
    nyquist = 0.5 / dt
    if not (math.isfinite(fc) and 0.0 < fc < nyquist):
        raise ValueError(f"f_cut: must lie in (0, {nyquist}) Hz (Nyquist of dt = {dt}), got {fc}")
    n = tw.size
    x = tt - np.mean(tt, axis=0, keepdims=True)
    power = np.abs(np.fft.rfft(x, axis=0)) ** 2
    weight = np.full(power.shape[0], 2.0)
    weight[0] = 1.0
    if n % 2 == 0:
        weight[-1] = 1.0
    power *= weight[:, None]
    freqs = np.fft.rfftfreq(n, d=dt)
    total = np.sum(power, axis=0)
    high = np.sum(power[freqs > fc], axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(total > 0.0, high / total, 0.0)
    return _result(share, scalar)


def saturation_fraction(
    t: ArrayLike, tau: ArrayLike, tau_max: ArrayLike, tol: float = _SATURATION_TOL, *,
    window: Window = None,
) -> FloatArray:
    """Share of the window's samples at the actuator limit, ``mean_k [|τ_k| >= τ_max(1 − tol)]``.

    ``tau_max`` is a scalar or per channel, > 0; ``tol`` in [0, 1) absorbs rounding in a clipped
    signal. Dimensionless, in [0, 1].
    """
    try:
        rel = float(tol)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"tol: expected a real number, got {tol!r}") from exc
    if not (0.0 <= rel < 1.0):
        raise ValueError(f"tol: must lie in [0, 1), got {rel}")
    _, (tt,), scalar = _prepare(t, {"tau": tau}, window)
    return _result(_saturation_fraction(np.abs(tt), _tau_limit(tau_max, tt.shape[1]), rel),
                   scalar)


def _tau_limit(tau_max: ArrayLike, c: int) -> FloatArray:
    limit = _per_channel("tau_max", tau_max, c)
    if np.any(limit <= 0.0):
        raise ValueError(f"tau_max: must be > 0, got {limit}")
    return limit


def _saturation_fraction(ab: FloatArray, limit: FloatArray, rel: float) -> FloatArray:
    return _mean(_saturated(ab, limit, rel))


def _saturated(ab: FloatArray, limit: FloatArray, rel: float) -> FloatArray:
    """1.0 at the samples at the actuator limit, else 0.0 (a mean of it is their share)."""
    return (ab >= limit[None, :] * (1.0 - rel)).astype(np.float64)


def limit_excursion(q: ArrayLike, q_min: ArrayLike, q_max: ArrayLike) -> FloatArray:
    """How far each sample lies outside the joint limits, ``max(q_min − q, q − q_max)``: > 0
    outside, ≤ 0 inside (the same subtraction as the engine's joint-limit events, so a count or
    a maximum over it equals theirs bit for bit). ``q`` (N, c), limits per channel."""
    qq = np.asarray(q, dtype=np.float64)
    c = qq.shape[1]
    lo = _per_channel("q_min", q_min, c)
    hi = _per_channel("q_max", q_max, c)
    return np.asarray(np.maximum(lo[None, :] - qq, qq - hi[None, :]))


def limit_depth(t: ArrayLike, q: ArrayLike, q_min: ArrayLike, q_max: ArrayLike, *,
                window: Window = None) -> FloatArray:
    """The deepest excursion beyond the joint limits over the window, ``max(0, max_k
    limit_excursion)`` (rad, m; 0 where the joint stayed within them)."""
    _, (qq,), scalar = _prepare(t, {"q": q}, window)
    return _result(_depth(limit_excursion(qq, q_min, q_max)), scalar)


def _depth(excursion: FloatArray) -> FloatArray:
    return np.asarray(_max(excursion, initial=0.0) + 0.0)


def limit_fraction(t: ArrayLike, q: ArrayLike, q_min: ArrayLike, q_max: ArrayLike, *,
                   window: Window = None) -> FloatArray:
    """The share of the window's samples outside the joint limits (dimensionless, [0, 1])."""
    _, (qq,), scalar = _prepare(t, {"q": q}, window)
    return _result(_mean(limit_excursion(qq, q_min, q_max) > 0.0), scalar)


# --------------------------------------------------------------------------------------------
# summary
# --------------------------------------------------------------------------------------------


def summary(
    t: ArrayLike,
    e: ArrayLike,
    tau: ArrayLike,
    *,
    q: ArrayLike | None = None,
    q_d: ArrayLike | None = None,
    q0: ArrayLike | None = None,
    tau_max: ArrayLike | None = None,
    q_min: ArrayLike | None = None,
    q_max: ArrayLike | None = None,
    window: Window = None,
    band: float = 0.02,
    atol: ArrayLike = 0.0,
    rise: tuple[float, float] = (0.1, 0.9),
    tail: float = 0.1,
) -> dict[str, FloatArray]:
    """Every metric of :data:`METRIC_NAMES`, per channel, over one window.

    Error metrics use ``e``; effort metrics use ``tau``; ``saturation_fraction`` is NaN where
    ``tau_max`` is None; ``limit_depth`` and ``limit_fraction`` (:func:`limit_depth`,
    :func:`limit_fraction`) are NaN without ``q`` (or ``q_d``) and both joint limits.

    Step metrics need ``q`` or ``q_d`` (the other is recovered as ``q_d = q + e`` or
    ``q = q_d − e``); without either they are NaN. With ``t1`` the window's last sample:
    ``y = q``, ``y_final = q_d(t1)``, ``y_initial = q0`` if given, else ``q`` at the window's
    first sample. ``overshoot`` and ``rise_time`` are those of :func:`overshoot` and
    :func:`rise_time` on these, for a set-point; on a joint whose reference moves within the
    window (``max |q_d − q_d(t1)| > 1e-9·max(1, |q_d(t1)|)``) they are NaN: a step response's
    overshoot and rise time mean nothing there (a sinusoid ending near 0 would otherwise report
    its tracking error as an overshoot of 1e16 %).

    ``settling_time`` is defined on the error, one rule for set-points and tracking: the first
    time after which ``|e| <= max(band·S, atol)`` at every later sample, with
    ``S = max_k |q_d(t_k) − y_initial|`` over the window (the largest excursion the reference
    asks of the joint), or ``|q_d(t1)|`` where that is zero. For a set-point (``q_d`` constant)
    ``|e| = |q − y_final|`` and ``S = |y_final − y_initial|``: exactly :func:`settling_time`, i.e.
    MATLAB ``stepinfo`` with ``SettlingTimeThreshold = band``. For a moving reference it is the
    time after which the tracking error stays within ``band`` of the motion's size. A
    disturbance window starting at rest on the reference has ``S ≈ 0``: pass ``atol`` there.
    """
    tt = _time_grid(t)
    ee, scalar = _signal("e", e, tt.size)
    taus, tau_scalar = _signal("tau", tau, tt.size)
    if taus.shape != ee.shape or tau_scalar != scalar:
        raise ValueError(
            f"tau: expected the shape of e {np.shape(np.asarray(e))}, "
            f"got {np.shape(np.asarray(tau))}"
        )
    c = ee.shape[1]
    rows = slice(None) if window is None else _window_slice(tt, window)
    frac = _fraction("band", band, closed_right=False)
    atol_arr = _check_atol(atol, c)

    # One pass: every signal is validated and windowed once, |e|, e², |τ|, τ² computed once, and
    # the public functions' kernels applied to them (so each value is theirs bit for bit); the
    # sums of the means and of the trapezoidal integrals are taken together (_column_sums).
    def win(a: FloatArray) -> FloatArray:
        return a[rows]

    tw, ew, tauw = win(tt), win(ee), win(taus)
    n = tw.shape[0]
    d = np.diff(tw)
    abs_e, sq_e = np.abs(ew), ew**2
    abs_tau, sq_tau = np.abs(tauw), tauw**2
    out: dict[str, FloatArray] = {"max_abs_error": _max(abs_e)}

    qq: FloatArray | None = None
    qd: FloatArray | None = None
    if q is not None:
        qq, q_scalar = _signal("q", q, tt.size)
        if qq.shape != ee.shape or q_scalar != scalar:
            raise ValueError(f"q: expected the shape of e, got {np.shape(np.asarray(q))}")
    if q_d is not None:
        qd, qd_scalar = _signal("q_d", q_d, tt.size)
        if qd.shape != ee.shape or qd_scalar != scalar:
            raise ValueError(f"q_d: expected the shape of e, got {np.shape(np.asarray(q_d))}")
    if qq is None and qd is not None:
        qq = qd - ee
    if qd is None and qq is not None:
        qd = qq + ee

    nan = np.full(c, np.nan)
    qw: FloatArray | None = None
    if qq is None or qd is None:
        out["settling_time"] = nan
        out["overshoot"] = nan.copy()
        out["rise_time"] = nan.copy()
    else:
        qw, qdw = win(qq), win(qd)
        y0 = qw[0].copy() if q0 is None else _per_channel("q0", q0, c)
        yf = qdw[-1]
        excursion = _max(np.abs(qdw - y0[None, :]))
        width = _band_width(frac, excursion, yf, atol_arr)
        out["settling_time"] = _settle_from_deviation(tw, ew, width)
        moving = _max(np.abs(qdw - yf[None, :])) > 1e-9 * np.maximum(1.0, np.abs(yf))
        r_lo, r_hi = _rise_limits(rise)
        out["overshoot"] = np.where(moving, np.nan, _overshoot(qw, yf, y0))
        out["rise_time"] = np.where(moving, np.nan, _rise_time(tw, qw, yf, y0, r_lo, r_hi))

    out["steady_state_error"] = _tail_mean(tw, abs_e, _fraction("tail", tail, closed_right=True))
    out["peak_tau"] = _max(abs_tau)

    # the means' sums (over the n samples) and the integrals' (over the n − 1 intervals)
    per_sample = [sq_e, abs_e, sq_tau]
    if tau_max is not None:
        per_sample.append(_saturated(abs_tau, _tau_limit(tau_max, c), _SATURATION_TOL))
    beyond = None
    if qw is not None and q_min is not None and q_max is not None:
        beyond = limit_excursion(qw, q_min, q_max)
        out["limit_depth"] = _depth(beyond)
        per_sample.append((beyond > 0.0).astype(np.float64))
    else:
        out["limit_depth"], out["limit_fraction"] = nan.copy(), nan.copy()
    sums = _column_sums(*per_sample)
    # np.mean is the sum over the count: the same division
    out["rmse"], out["mae"], out["rms_tau"] = np.sqrt(sums[0] / n), sums[1] / n, \
        np.sqrt(sums[2] / n)
    out["saturation_fraction"] = nan.copy() if tau_max is None else sums[3] / n
    if beyond is not None:
        out["limit_fraction"] = sums[-1] / n
    integrals = _column_sums(_trapezoid_terms(abs_e, d), _trapezoid_terms(sq_e, d),
                             _trapezoid_terms(_weighted(tw, abs_e), d),
                             _trapezoid_terms(sq_tau, d), _variation(tauw))
    out["iae"], out["ise"], out["itae"], out["control_energy"] = integrals[:4]
    out["chattering"] = integrals[4] / (tw[-1] - tw[0])
    return {name: _result(out[name], scalar) for name in METRIC_NAMES}
