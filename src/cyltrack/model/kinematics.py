"""Tool-tip kinematics of the cylindrical arm.

The tip is at radius q3 from the vertical axis, at azimuth θ1 and height q2 (the tip datum of
the docs' *Corrections*, §1): p = (q3 cos θ1, q3 sin θ1, q2) in metres, in the robot's base frame.
Functions accept one point (shape (3,)) or a path (shape (N, 3)).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from cyltrack.model.params import ArmParameters
from cyltrack.validation import FloatArray

_JOINT_NAMES = ("theta1", "q2", "q3")
_UNITS = ("rad", "m", "m")


class UnreachableError(ValueError):
    """A point or joint configuration lies outside the arm's joint limits."""

    def __init__(self, message: str, index: int, joint: int, value: float, limit: float) -> None:
        super().__init__(message)
        self.index = index
        self.joint = joint
        self.value = value
        self.limit = limit


def _points(name: str, x: ArrayLike) -> tuple[FloatArray, bool]:
    arr = np.asarray(x, dtype=np.float64)
    single = arr.ndim == 1
    arr2 = np.atleast_2d(arr)
    if arr2.ndim != 2 or arr2.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (3,) or (N, 3), got {arr.shape}")
    if not np.all(np.isfinite(arr2)):
        row = int(np.argwhere(~np.isfinite(arr2))[0, 0])
        raise ValueError(f"{name}: must be finite; row {row} is {arr2[row]}")
    return arr2, single


def forward_kinematics(q: ArrayLike) -> FloatArray:
    """Joint coordinates → tool-tip position (x, y, z), m."""
    qq, single = _points("q", q)
    out = np.column_stack((qq[:, 2] * np.cos(qq[:, 0]), qq[:, 2] * np.sin(qq[:, 0]), qq[:, 1]))
    return out[0] if single else out


def inverse_kinematics(p: ArrayLike, *, unwrap: bool = True) -> FloatArray:
    """Tool-tip position (x, y, z) → joints (θ1, q2, q3) with q3 ≥ 0.

    For a path, θ1 is unwrapped (continuous, no 2π jumps) when ``unwrap``. On the axis (r = 0) θ1
    is undefined; it is set to 0 there (or held from the previous point along a path).
    """
    pp, single = _points("p", p)
    r = np.hypot(pp[:, 0], pp[:, 1])
    theta = np.arctan2(pp[:, 1], pp[:, 0])
    on_axis = r == 0.0
    if np.any(on_axis) and not single:
        for i in np.flatnonzero(on_axis):
            theta[i] = theta[i - 1] if i > 0 else 0.0
    if unwrap and not single:
        theta = unwrap_theta(theta)
    out = np.column_stack((theta, pp[:, 2], r))
    return out[0] if single else out


def jacobian(q: ArrayLike) -> FloatArray:
    """∂p/∂q at q, shape (3, 3) (or (N, 3, 3) for a path); ṗ = J q̇."""
    qq, single = _points("q", q)
    c, s, r = np.cos(qq[:, 0]), np.sin(qq[:, 0]), qq[:, 2]
    J = np.zeros((qq.shape[0], 3, 3))
    J[:, 0, 0], J[:, 0, 2] = -r * s, c
    J[:, 1, 0], J[:, 1, 2] = r * c, s
    J[:, 2, 1] = 1.0
    return J[0] if single else J


def unwrap_theta(theta: ArrayLike) -> FloatArray:
    """Remove 2π jumps from a sequence of azimuths so the path is continuous."""
    th = np.asarray(theta, dtype=np.float64)
    if th.ndim != 1:
        raise ValueError(f"theta: expected a 1-D sequence, got shape {th.shape}")
    return np.unwrap(th)


def check_reachable(q: ArrayLike, params: ArmParameters | None = None, *,
                    check_theta: bool = True) -> None:
    """Raise :class:`UnreachableError` naming the first configuration outside the joint limits.

    ``check_theta=False`` skips θ1's limit (an unwrapped path may legitimately leave [−π, π] if the
    arm has a slip ring; the default limits say it has not).
    """
    prm = params or ArmParameters()
    qq, single = _points("q", q)
    lo = np.asarray(prm.q_min)
    hi = np.asarray(prm.q_max)
    bad = (qq < lo) | (qq > hi)
    if not check_theta:
        bad[:, 0] = False
    rows = np.flatnonzero(bad.any(axis=1))
    if rows.size == 0:
        return
    i = int(rows[0])
    j = int(np.flatnonzero(bad[i])[0])
    is_low = bool(qq[i, j] < lo[j])
    limit = float(lo[j] if is_low else hi[j])
    where = "" if single else f"point {i}: "
    raise UnreachableError(
        f"{where}{_JOINT_NAMES[j]} = {qq[i, j]:.6g} {_UNITS[j]} is "
        f"{'below the lower' if is_low else 'above the upper'} limit {limit:.6g} {_UNITS[j]}"
        f" (joint {j + 1}; tip at {np.round(forward_kinematics(qq[i]), 6).tolist()} m)",
        index=i, joint=j + 1, value=float(qq[i, j]), limit=limit)
