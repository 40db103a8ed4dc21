"""Argument checks shared by every layer: each error names the argument and the constraint."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def vector(name: str, value: ArrayLike, n: int = 3) -> FloatArray:
    """Return ``value`` as a finite float64 vector of length ``n`` or raise ``ValueError``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected {n} real numbers, got {value!r}") from exc
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = [i + 1 for i in range(n) if not math.isfinite(arr[i])]
        raise ValueError(f"{name}: must be finite, joint(s) {bad} are {arr[np.array(bad) - 1]}")
    return np.ascontiguousarray(arr)


def finite(name: str, value: float) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a real number, got {value!r}") from exc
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
