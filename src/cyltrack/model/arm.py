"""The consistent cylindrical arm: constants (:class:`ArmParameters`) plus pure dynamics.

State layout and units, used by every layer of cyltrack:

=====  ========  =========================  ============  =====================
index  joint     q                          q̇             τ
=====  ========  =========================  ============  =====================
0      1 (R)     θ1, rotation about z, rad  rad/s         N·m
1      2 (P)     q2, carriage height, m     m/s           N
2      3 (P)     q3, tip radius, m          m/s           N
=====  ========  =========================  ============  =====================

:class:`CylindricalArm` holds no state: every method takes ``(q, q̇, …)`` and returns new arrays,
computed by the same compiled kernels (:mod:`cyltrack.model.dynamics`) the simulator calls.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from cyltrack import validation as v
from cyltrack.model import dynamics as dyn
from cyltrack.model.params import ArmParameters
from cyltrack.validation import FloatArray


class CylindricalArm:
    """An R-P-P arm with the Lagrangian dynamics (docs, *Corrections* §1) (see :mod:`.dynamics`).

    ``CylindricalArm()`` is Table 1 with the stated assumptions; keyword arguments override fields
    of :class:`ArmParameters` (``CylindricalArm(payload=0.5)``), or pass ``params=``.
    """

    __slots__ = ("params",)
    params: ArmParameters

    def __init__(self, params: ArmParameters | None = None, **overrides: Any) -> None:
        if params is not None and not isinstance(params, ArmParameters):
            raise ValueError(f"params: expected ArmParameters, got {type(params).__name__}")
        base = params if params is not None else ArmParameters()
        object.__setattr__(self, "params", base.replace(**overrides) if overrides else base)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"CylindricalArm is immutable; use with_payload/perturbed ({name})")

    def __repr__(self) -> str:
        return f"CylindricalArm({self.params!r})"

    def __reduce__(self) -> tuple[type, tuple[ArmParameters]]:
        # rebuilt through __init__ (pickle's default would set attributes, which is refused),
        # so arms can go to worker processes and Dask
        return (CylindricalArm, (self.params,))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, CylindricalArm) and other.params == self.params

    def __hash__(self) -> int:
        return hash(self.params)

    # -- the packed form the kernels read ---------------------------------------------------
    def pack(self) -> FloatArray:
        return self.params.pack()

    # -- dynamics --------------------------------------------------------------------------
    def mass_matrix(self, q: ArrayLike) -> FloatArray:
        """M(q), (3, 3), kg and kg·m²."""
        out = np.empty((3, 3))
        dyn.mass_matrix_k(self.pack(), v.vector("q", q), out)
        return out

    def coriolis(self, q: ArrayLike, qd: ArrayLike) -> FloatArray:
        """C(q, q̇), (3, 3), the Christoffel matrix: C q̇ is the Coriolis/centripetal force."""
        out = np.empty((3, 3))
        dyn.coriolis_k(self.pack(), v.vector("q", q), v.vector("qd", qd), out)
        return out

    def gravity(self, q: ArrayLike) -> FloatArray:
        """G(q), (3,)."""
        out = np.empty(3)
        dyn.gravity_k(self.pack(), v.vector("q", q), out)
        return out

    def friction(self, qd: ArrayLike) -> FloatArray:
        """F(q̇) = b q̇ + f_c tanh(q̇/v_c), (3,)."""
        out = np.empty(3)
        dyn.friction_k(self.pack(), v.vector("qd", qd), out)
        return out

    def bias(self, q: ArrayLike, qd: ArrayLike) -> FloatArray:
        """C(q, q̇) q̇ + G(q) + F(q̇), (3,)."""
        out = np.empty(3)
        dyn.bias_k(self.pack(), v.vector("q", q), v.vector("qd", qd), out)
        return out

    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> FloatArray:
        """τ = M q̈ + C q̇ + G + F."""
        out = np.empty(3)
        dyn.inverse_dynamics_k(self.pack(), v.vector("q", q), v.vector("qd", qd),
                               v.vector("qdd", qdd), out)
        return out

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> FloatArray:
        """q̈ = M⁻¹ (τ − C q̇ − G − F)."""
        out = np.empty(3)
        dyn.forward_dynamics_k(self.pack(), v.vector("q", q), v.vector("qd", qd),
                               v.vector("tau", tau), out)
        return out

    def energy(self, q: ArrayLike, qd: ArrayLike) -> float:
        """Kinetic plus gravitational energy, J (potential zero at q2 = 0)."""
        return float(dyn.energy_k(self.pack(), v.vector("q", q), v.vector("qd", qd)))

    # -- variants --------------------------------------------------------------------------
    def with_payload(self, mass: float) -> CylindricalArm:
        """The same arm carrying a point mass ``mass`` (kg) at the tool tip."""
        return CylindricalArm(self.params, payload=v.nonnegative("mass", mass))

    def perturbed(self, rng: np.random.Generator, rel: float) -> CylindricalArm:
        """A new arm whose m1, m2, m3, I3 and payload are each scaled by 1 + U(−rel, rel).

        I1 and I2 follow m1 and m2 (they are derived from them). ``rel`` must be in [0, 1).
        """
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")
        rel = v.nonnegative("rel", rel)
        if rel >= 1.0:
            raise ValueError(f"rel: must be < 1 (masses stay positive), got {rel}")
        names = ("m1", "m2", "m3", "I3", "payload")
        scale = 1.0 + rng.uniform(-rel, rel, size=len(names))
        p = self.params
        return CylindricalArm(p, **{n: getattr(p, n) * s for n, s in zip(names, scale,
                                                                         strict=True)})
