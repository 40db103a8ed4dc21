"""Argument checks shared by every layer: each error names the argument and the constraint.

Types: a wrong type raises :class:`ArgumentTypeError`, a ``TypeError`` that is also a
``ValueError`` (as numpy's ``AxisError`` is both a ``ValueError`` and an ``IndexError``), so code
that catches ``ValueError`` for bad input keeps catching it. numpy integer types count as
integers, numpy floating types as real numbers; a bool is not a number and a string is never
read as one.

Sizes: :data:`LIMITS` is the one table of the resource bounds a run, a scenario file, the API or a
G-code file is checked against before any work, each with the reason for its number. An input
over a limit is bad input like any other (``ValueError`` naming the argument or key and the
limit; exit 2 in the command).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


class ArgumentTypeError(TypeError, ValueError):
    """An argument of the wrong type. Both a ``TypeError`` (what it is) and a ``ValueError``
    (what cyltrack raised for every bad argument before, and what its commands catch)."""


@dataclass(frozen=True)
class Limit:
    """A resource bound: ``value`` in ``unit``, and why that number."""

    value: float
    unit: str
    reason: str


GIB = 1 << 30

#: every resource bound, by name; the README's "Limits" section lists the same table
LIMITS: dict[str, Limit] = {
    "steps": Limit(
        10_000_000, "control periods per run",
        "2.8 h of motion at 1 kHz, longer than any print or experiment the arm runs; a saved "
        "run keeps ~30 doubles a period (2.4 GB at this limit)"),
    "substeps": Limit(
        1_000, "RK4 steps per control period",
        "at 1 kHz this is a 1 µs step, 10^3 below the arm's fastest time constant; finer steps "
        "only add round-off"),
    "integration": Limit(
        1_000_000_000, "RK4 steps per run (periods × substeps)",
        "~11 ns each on one core: some 10-20 s of plant integration per rollout"),
    "harmonics": Limit(
        10_000, "sinusoids per joint of an uncertain reference (n_harmonics)",
        "a random-phase multisine is Gaussian-like from a few dozen sinusoids on; the shipped "
        "scenario uses 8"),
    "noise_components": Limit(
        10_000, "sinusoids of a band-limited noise (n)",
        "as for harmonics: the process is Gaussian-like from a few dozen on; the default is 64"),
    "terms": Limit(
        2_000_000_000, "sinusoid evaluations to sample a run's multisines (components × samples)",
        "~10 ns each: at most some 20 s of sampling before the run starts"),
    "memory": Limit(
        4 * GIB, "bytes of the arrays a run (or a batch) samples and keeps",
        "a share of a small shared machine (a 2-core box with 8-24 GB) one process may take; a "
        "batch that needs more runs in chunks or saves metrics only"),
    "centres": Limit(
        10_000, "centres of a neural law's network (n_centres)",
        "the shipped law uses 50 (~5-9 ns a centre and period): 10^4 would cost 50-90 µs a "
        "period"),
    "fuzzy_sets": Limit(
        1_000, "fuzzy sets per variable (n_sets)",
        "the rule table holds n² entries; the shipped law uses 7"),
    "gcode_number": Limit(
        1e9, "magnitude of a G-code word's value (file units)",
        "10^9 mm is 1000 km: no machine's coordinate, feed or dwell comes near it"),
    "arc_turns": Limit(
        1_000, "extra full turns of a G2/G3 arc (P)",
        "a helix of 1000 turns is already a spring, not a toolpath"),
    "arc_chords": Limit(
        1_000_000, "chords one G2/G3 arc is cut into",
        "at 16 bytes a chord point, 16 MB for one arc"),
    "layer": Limit(
        1_000_000, "magnitude of a ;LAYER:n marker's number",
        "a 1 km part at 1 mm layers has 10^6 layers"),
    "line_number": Limit(
        2**31 - 1, "G-code line number (N)",
        "firmware keeps N in a signed 32-bit integer"),
    "integer": Limit(
        2**53, "magnitude of an integer gain",
        "gains are packed as float64 for the compiled law, which is exact up to 2^53"),
}


def limit_error(key: str, name: str, value: float) -> ValueError:
    """The error for ``name`` = ``value`` over ``LIMITS[key]``."""
    lim = LIMITS[key]
    return ValueError(f"{name}: {value:.6g} exceeds the limit of {lim.value:.6g} {lim.unit} "
                      f"(cyltrack.validation.LIMITS[{key!r}]: {lim.reason})")


def within(key: str, name: str, value: float) -> None:
    """Raise :func:`limit_error` if ``value`` exceeds ``LIMITS[key]``."""
    if not value <= LIMITS[key].value:
        raise limit_error(key, name, value)


def _type_name(value: Any) -> str:
    return type(value).__name__


def is_real(value: Any) -> bool:
    """A real number: int, float or a numpy integer/floating scalar, never a bool or a str."""
    if type(value) is float or type(value) is int:  # the common cases, without the ABC checks
        return True
    if isinstance(value, bool | np.bool_):
        return False
    return isinstance(value, numbers.Real | np.integer | np.floating)


def is_integer(value: Any) -> bool:
    """An int or a numpy integer scalar, never a bool."""
    return not isinstance(value, bool | np.bool_) and isinstance(value, numbers.Integral)


def integer(name: str, value: Any, *, minimum: int | None = None,
            maximum: int | None = None, limit: str | None = None) -> int:
    """``value`` as an int (numpy integers too; no bool, float or str), within the bounds and
    ``LIMITS[limit]``."""
    what = "an integer" + ("" if minimum is None else f" >= {minimum}")
    if not is_integer(value):
        raise ArgumentTypeError(f"{name}: must be {what}, got {value!r} "
                                f"({_type_name(value)})")
    n = int(value)
    if minimum is not None and n < minimum:
        raise ValueError(f"{name}: must be {what}, got {n}")
    if maximum is not None and n > maximum:
        raise ValueError(f"{name}: must be <= {maximum}, got {n}")
    if limit is not None:
        within(limit, name, n)
    return n


def vector(name: str, value: ArrayLike, n: int = 3) -> FloatArray:
    """Return ``value`` as a finite float64 vector of length ``n`` or raise."""
    if isinstance(value, str | bytes):
        raise ArgumentTypeError(f"{name}: expected {n} real numbers, got {value!r}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nesting
        raise ValueError(f"{name}: expected {n} real numbers, got {value!r}") from exc
    if raw.dtype.kind not in "iuf" and not (raw.dtype == object and raw.size and all(
            is_real(x) for x in raw.ravel())):
        raise ArgumentTypeError(f"{name}: expected {n} real numbers, got {value!r}")
    arr = raw.astype(np.float64)
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = [i + 1 for i in range(n) if not math.isfinite(arr[i])]
        raise ValueError(f"{name}: must be finite, joint(s) {bad} are {arr[np.array(bad) - 1]}")
    return np.ascontiguousarray(arr)


def real(name: str, value: Any) -> float:
    """``value`` as a float: a real number (see :func:`is_real`) or a 0-d numeric array."""
    if is_real(value):
        return float(value)
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        return float(value)
    raise ArgumentTypeError(f"{name}: expected a real number, got {value!r} "
                            f"({_type_name(value)})")


def finite(name: str, value: float) -> float:
    x = real(name, value)
    if not math.isfinite(x):
        raise ValueError(f"{name}: must be finite, got {x}")
    return x


def positive(name: str, value: float) -> float:
    x = finite(name, value)
    if x <= 0.0:
        raise ValueError(f"{name}: must be > 0, got {x}")
    return x


def nonnegative(name: str, value: float) -> float:
    x = finite(name, value)
    if x < 0.0:
        raise ValueError(f"{name}: must be >= 0, got {x}")
    return x


def seed(name: str, value: Any) -> int | None:
    """A seed: None (fresh entropy) or an integer >= 0, as ``numpy.random.SeedSequence`` takes."""
    if value is None:
        return None
    return integer(name, value, minimum=0)


def periods(duration: float, dt: float, *, duration_name: str = "duration",
            dt_name: str = "dt_control") -> int:
    """The number of control periods of a run: ``duration`` a whole multiple of ``dt``, within
    ``LIMITS["steps"]`` (checked before the ratio is rounded, so 1e300 / 1e-300 is an error,
    not an overflow)."""
    dt = positive(dt_name, dt)
    duration = positive(duration_name, duration)
    ratio = duration / dt
    if not ratio <= LIMITS["steps"].value:
        raise limit_error("steps", f"{duration_name} / {dt_name}", ratio)
    n = round(ratio)
    if n < 1 or abs(n * dt - duration) > 1e-9 * max(duration, 1.0):
        raise ValueError(f"{duration_name}: must be a whole multiple of {dt_name} = {dt} s, got "
                         f"{duration} ({ratio:.6g} periods)")
    return int(n)


def triple(name: str, value: Sequence[float] | ArrayLike, *, lower: float | None = None,
           strict: bool = False) -> tuple[float, float, float]:
    """A per-joint triple of finite numbers, optionally bounded below (``> lower`` if strict)."""
    if (isinstance(value, tuple) and len(value) == 3
            and all(type(x) is float and math.isfinite(x) for x in value)):
        # the common case (a frozen dataclass revalidated by ``replace``) without numpy: a Monte
        # Carlo sweep builds one parameter set per rollout
        arr: Sequence[float] | FloatArray = value
    else:
        arr = vector(name, value, 3)
    if lower is not None:
        for i, x in enumerate(arr):
            if (strict and x <= lower) or (not strict and x < lower):
                op = ">" if strict else ">="
                raise ValueError(f"{name}: joint {i + 1} must be {op} {lower}, got {x}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))
