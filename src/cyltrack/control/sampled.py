"""Sampled-data limits: per joint, the number that says whether a law is stable at the control
period, and the bound it must stay under. Checked before every run.

A law runs once per period h = dt and its torque is held in between (zero-order hold). A gain
that is fine in continuous time can make the sampled loop unstable: then the state does not
settle but limit-cycles at the sampling rate (numerical chattering), which the tracking error
barely shows. :meth:`cyltrack.control.base.Controller.sampled_data_check` returns one
:class:`SampledDataRecord` per joint; the simulator calls it before a run
(:func:`check_before_run`), keeps the records in ``config["sampled_data"]`` and warns with a
:class:`SampledDataWarning` for each over its bound.

The workspace
-------------
M is diagonal for this arm (:mod:`cyltrack.model.dynamics`), so each joint is analysed alone with
its nominal inertia M̂_jj: M̂22 = m2 + m3 + m_p and M̂33 = m3 + m_p are constants, and
M̂11(q3) = J0 + m3 (q3 − c3)² + m_p q3² is a convex quadratic in q3 with its vertex at
q3* = m3 c3/(m3 + m_p); over the box [q_min, q_max] its minimum is at q3* clipped to the box
and its maximum at an end (:func:`inertia_range`).

The sliding-mode family (smc, asmc-nn, asmc-gain, smc-paper, asmc-nn-paper)
----------------------------------------------------------------------------
With the nominal model, the sliding variable obeys M ṡ = −u + Δ (the skew C s coupling left
out), u the law's feedback on s. Linearised at s = 0, u = g s with g = K_D + K·sw'(0) (sw'(0) =
1/ε for ``ratio``, ``sat`` and ``tanh``; infinite for ``sign``). Held over the period, u_k =
g s_k makes ṡ constant on [t_k, t_k+1), so

    s_{k+1} = (1 − h g / M) s_k,

stable iff |1 − h g/M| < 1, i.e. 0 < h g/M < 2. The number is h·g / min M̂_jj (the worst case
over the workspace), bound 2; the sampled loop oscillates (1 − hg/M < 0) from 1 on. On the
plant, M is the true inertia: with a mass error the true number is the value · M̂/M. The
first-order form neglects the O(hλ) drift of q̈_r = q̈_d + λė within a period. For asmc-gain K is
its largest adapted gain K_max; for asmc-nn the network term is left out (its slope in s depends
on the learned weights). The printed laws (smc-paper, asmc-nn-paper) have the opposite sign,
s_{k+1} = (1 + h g/M) s_k: unstable at any period, whatever this number says.

With the implicit discretisation (:mod:`cyltrack.control.sliding`) the law commands
u_k = (M̂/h)(s_k − s_{k+1}) with s_{k+1} the root of the implicit step, so h g/M̂ = 1 − ∂s_{k+1}/
∂s_k: with a = 1 + h K_D/M̂ and b = h K/M̂, at s = 0 this is x/(1 + x), x = h(K_D + K sw'(0))/M̂,
below 1 for every h (the implicit Euler step of a monotone feedback is contractive), and exactly
1 for ``sign`` with K > 0 (deadbeat inside the band). On a plant with inertia M the loop is
s_{k+1} = (1 − (M̂/M)·value) s_k: stable for any M > M̂/2.

The others
----------
- **PID, PD + gravity, CTC**: the spectral radius ρ of the sampled linear loop, bound 1 (the
  standard sampled-data test: G. F. Franklin, J. D. Powell & M. Workman, *Digital Control of
  Dynamic Systems*, 3rd ed., 1998, ch. 4 and 6). Per joint the plant is the double integrator
  M ë = −u (gravity compensated, Coriolis and friction left out: the loop linearised at rest),
  advanced exactly over the period with u held: e⁺ = e + h ė − h² u/(2M), ė⁺ = ė − h u/M;
  the law's own discrete integrator and filter as implemented. For PID and PD the maximum over a
  grid of M̂11 across the workspace; for CTC the model cancels M (ë = −K_v ė_k − K_p e_k held).
- **fsmc**: explicit, the spectral radius of the loop linearised at s = 0, including the
  backward difference ṡ and its low-pass (state s_k, s_{k−1}, ṡ_f); with u1, u2 the slopes of
  the fuzzy surface at the origin the feedback is u = K_D s + K (u1 s/φ_s + u2 ṡ_f/φ_ṡ); bound
  1. Implicit, 1 − ∂s_{k+1}/∂s_k at 0 as above, bound 2.
- **stsmc**: explicit, the linear term's h K_D / min M̂_jj, bound 2. The super-twisting terms have
  no such number: k1|s|^½ sgn s has an infinite slope at 0, and sampled they do not diverge but
  keep s in a band of width O(h²) (A. Levant, "Sliding order and sliding accuracy in sliding mode
  control", Int. J. Control 58(6), 1993), with v stepping by h k2 each sample. Implicit, as the
  implicit sliding laws (1 with a twisting term: deadbeat inside its band).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from cyltrack.model.params import ArmParameters
from cyltrack.validation import FloatArray

if TYPE_CHECKING:
    from cyltrack.control.base import Controller

#: the bound on h·g/M (first-order loop s⁺ = (1 − hg/M) s) and on a spectral radius
FIRST_ORDER_BOUND = 2.0
SPECTRAL_BOUND = 1.0
#: points of the M̂11 grid over the workspace for the spectral-radius numbers
GRID = 257

EXPLICIT_FIRST_ORDER = ("dt·(K_D + K·sw'(0))/min M̂_jj over the workspace: the sampled loop "
                        "s⁺ = (1 − dt·g/M) s is stable iff below 2")
IMPLICIT_FIRST_ORDER = ("1 − ∂s_{k+1}/∂s_k at s = 0, the dt·g/M̂ of the implicit step "
                        "(below 1 at any dt, 1 when deadbeat); stable iff below 2")
SPECTRAL = ("spectral radius of the sampled linear loop (double integrator under the hold, the "
            "law's discrete filters), max over the workspace's M̂_jj; stable iff below 1")


@dataclass(frozen=True)
class SampledDataRecord:
    """One joint's sampled-data number: ``law``, ``joint`` (1, 2 or 3), ``value``, the ``bound``
    it must stay under, and ``quantity``, what the number is (module docstring)."""

    law: str
    joint: int
    value: float
    bound: float
    quantity: str

    @property
    def exceeded(self) -> bool:
        """value ≥ bound (an infinite or NaN value counts as over)."""
        return not self.value < self.bound

    def as_dict(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "exceeded": self.exceeded}


class SampledDataWarning(UserWarning):
    """A law's sampled-data number is over its bound at the run's control period: the sampled
    loop is unstable there and limit-cycles (chattering). ``record`` is the
    :class:`SampledDataRecord`, ``dt`` the period."""

    def __init__(self, record: SampledDataRecord, dt: float) -> None:
        self.record = record
        self.dt = dt
        super().__init__(
            f"{record.law}: joint {record.joint}: sampled-data number {record.value:.4g} is "
            f"over its bound {record.bound:g} at dt = {dt:g} s ({record.quantity}); the sampled "
            f"loop is unstable there and chatters")


def positive_dt(dt: float) -> float:
    """``dt`` as a float, or ValueError unless a finite number > 0."""
    if isinstance(dt, bool) or not isinstance(dt, int | float | np.integer | np.floating) or not (
            math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: must be a finite number > 0, got {dt!r}")
    return float(dt)


def _nominal(nominal: Any) -> ArmParameters:
    if not isinstance(nominal, ArmParameters):
        raise ValueError(f"nominal: expected ArmParameters (the nominal arm's .params), got "
                         f"{type(nominal).__name__}")
    return nominal


def inertia_range(nominal: ArmParameters, q_min: Sequence[float] | None = None,
                  q_max: Sequence[float] | None = None) -> FloatArray:
    """(3, 2): min and max of M̂_jj over the box [q_min, q_max] (default: ``nominal``'s limits).

    M̂11(q3) = J0 + m3 (q3 − c3)² + m_p q3² is smallest at q3* = m3 c3/(m3 + m_p) clipped to the
    box, largest at an end; M̂22 = m2 + m3 + m_p and M̂33 = m3 + m_p are constants.
    """
    p = _nominal(nominal)
    lo = p.q_min if q_min is None else tuple(float(x) for x in q_min)
    hi = p.q_max if q_max is None else tuple(float(x) for x in q_max)
    if len(lo) != 3 or len(hi) != 3 or not lo[2] <= hi[2]:
        raise ValueError(f"q_min, q_max: expected 3 limits each with q_min[2] <= q_max[2], got "
                         f"{lo} and {hi}")

    def m11(q3: float) -> float:
        return p.J0 + p.m3 * (q3 - p.c3) ** 2 + p.payload * q3 * q3

    vertex = min(max(p.m3 * p.c3 / (p.m3 + p.payload), lo[2]), hi[2])
    mz, m3 = p.m2 + p.m3 + p.payload, p.m3 + p.payload
    return np.array([[m11(vertex), max(m11(lo[2]), m11(hi[2]))], [mz, mz], [m3, m3]])


def _inertia_grid(rng: FloatArray) -> FloatArray:
    lo, hi = float(rng[0]), float(rng[1])
    return np.array([lo]) if hi <= lo else np.linspace(lo, hi, GRID)


def first_order_number(dt: float, gain: float, inertia: float, implicit: bool,
                       deadbeat: bool) -> float:
    """dt·g/M for the explicit law; x/(1 + x), x = dt·g/M, for the implicit one, or 1 when its
    step is deadbeat at 0 (a set-valued switch or twisting term with a positive gain)."""
    x = dt * gain / inertia
    if not implicit:
        return x
    if deadbeat or math.isinf(x):
        return 1.0
    return x / (1.0 + x)


def switching_records(law: str, nominal: ArmParameters, dt: float, *, kd: Sequence[float],
                      k: Sequence[float], eps: Sequence[float], switch: str, implicit: bool,
                      q_min: Sequence[float] | None = None,
                      q_max: Sequence[float] | None = None) -> list[SampledDataRecord]:
    """The sliding-mode family's number per joint (module docstring): explicit,
    dt·(K_D + K sw'(0))/min M̂_jj; implicit, its x/(1 + x) (1 for ``sign``); bound 2."""
    from cyltrack.control.sliding import switch_slope

    h = positive_dt(dt)
    m = inertia_range(nominal, q_min, q_max)
    out = []
    for j in range(3):
        slope = switch_slope(switch, eps[j])
        g = kd[j] + (k[j] * slope if k[j] > 0.0 else 0.0)
        value = first_order_number(h, g, m[j, 0], implicit, switch == "sign" and k[j] > 0.0)
        out.append(SampledDataRecord(law, j + 1, value, FIRST_ORDER_BOUND,
                                     IMPLICIT_FIRST_ORDER if implicit else EXPLICIT_FIRST_ORDER))
    return out


def pid_matrix(dt: float, inertia: float, kp: float, ki: float, kd: float,
               tf: float) -> FloatArray:
    """The sampled PID loop on one joint, x = (e, ė, I, y_prev) → x⁺ (module docstring), as the
    law runs it: y = y_prev + α(ė − y_prev), α = dt/(T_f + dt); u = K_p e + K_i I + K_d y;
    I⁺ = I + e dt; the plant advances exactly under the hold."""
    h, m = dt, inertia
    al = h / (tf + h)
    y = np.array([0.0, al, 0.0, 1.0 - al])
    u = np.array([kp, 0.0, ki, 0.0]) + kd * y
    return np.array([np.array([1.0, h, 0.0, 0.0]) - h * h / (2.0 * m) * u,
                     np.array([0.0, 1.0, 0.0, 0.0]) - h / m * u,
                     [h, 0.0, 1.0, 0.0], y])


def pd_matrix(dt: float, inertia: float, kp: float, kd: float) -> FloatArray:
    """The sampled PD loop on one joint, x = (e, ė): u = K_p e + K_d ė held over the period."""
    h, m = dt, inertia
    u = np.array([kp, kd])
    return np.array([np.array([1.0, h]) - h * h / (2.0 * m) * u, np.array([0.0, 1.0]) - h / m * u])


def ctc_matrix(dt: float, kp: float, kv: float) -> FloatArray:
    """The sampled computed-torque loop on one joint, x = (e, ė): ë = −(K_v ė_k + K_p e_k)."""
    h = dt
    return np.array([[1.0 - h * h * kp / 2.0, h - h * h * kv / 2.0], [-h * kp, 1.0 - h * kv]])


def fsmc_matrix(dt: float, inertia: float, kd: float, k: float, phi_s: float, phi_sd: float,
                tf: float, u1: float, u2: float) -> FloatArray:
    """The explicit fuzzy SMC loop linearised at s = 0, x = (s_k, s_{k−1}, ṡ_f,k−1) → x⁺:
    ṡ_f,k = ṡ_f,k−1 + α((s_k − s_{k−1})/dt − ṡ_f,k−1), α = dt/(T_f + dt);
    u_k = K_D s_k + K (u1 s_k/φ_s + u2 ṡ_f,k/φ_ṡ); s_{k+1} = s_k − dt u_k / M."""
    h, m = dt, inertia
    al = h / (tf + h)
    d = np.array([al / h, -al / h, 1.0 - al])
    u = np.array([kd + k * u1 / phi_s, 0.0, 0.0]) + (k * u2 / phi_sd) * d
    return np.array([np.array([1.0, 0.0, 0.0]) - h / m * u, [1.0, 0.0, 0.0], d])


def fsmc_implicit_number(dt: float, inertia: float, kd: float, k: float, phi_s: float,
                         phi_sd: float, u1: float, u2: float) -> float:
    """1 − ∂s_{k+1}/∂s_k at s = 0 of the implicit fuzzy step a s⁺ + b u_f(s⁺/φ_s, (s⁺ − s)/
    (dt φ_ṡ)) = s (:mod:`.fsmc`), linearised with the surface's slopes u1, u2 at the origin:
    ∂s⁺/∂s = (1 + β2)/(a + β1 + β2), a = 1 + dt K_D/M, β1 = dt K u1/(M φ_s), β2 = K u2/(M φ_ṡ)."""
    a = 1.0 + dt * kd / inertia
    b1 = dt * k * u1 / (inertia * phi_s)
    b2 = k * u2 / (inertia * phi_sd)
    return 1.0 - (1.0 + b2) / (a + b1 + b2)


def spectral_records(law: str, nominal: ArmParameters, dt: float, matrix: Any,
                     q_min: Sequence[float] | None = None,
                     q_max: Sequence[float] | None = None) -> list[SampledDataRecord]:
    """ρ of ``matrix(j, M)`` per joint j, maximised over a grid of M̂_jj across the workspace;
    bound 1."""
    positive_dt(dt)
    m = inertia_range(nominal, q_min, q_max)
    out = []
    for j in range(3):
        # one eigvals call over the grid's stack (numpy loops LAPACK's geev per matrix, so each
        # spectrum is the one a call per matrix gives)
        stack = np.stack([np.asarray(matrix(j, float(mj)), dtype=np.float64)
                          for mj in _inertia_grid(m[j])])
        rho = float(np.max(np.abs(np.linalg.eigvals(stack))))
        out.append(SampledDataRecord(law, j + 1, rho, SPECTRAL_BOUND, SPECTRAL))
    return out


def check_before_run(controller: Controller, nominal: ArmParameters, dt: float,
                     plant: ArmParameters) -> list[dict[str, Any]]:
    """The controller's records at ``dt`` over the plant's [q_min, q_max] box, as dicts (what
    a run keeps in ``config["sampled_data"]``); a :class:`SampledDataWarning` for each over its
    bound, attributed to the caller of ``simulate`` / ``simulate_batch``."""
    records = controller.sampled_data_check(nominal, dt, q_min=plant.q_min, q_max=plant.q_max)
    for r in records:
        if r.exceeded:
            # check_before_run ← prepare ← simulate / simulate_batch ← the caller
            warnings.warn(SampledDataWarning(r, dt), stacklevel=4)
    return [r.as_dict() for r in records]
