"""The arm's constants: Table 1 of the paper plus every assumption the paper leaves unstated.

=========  ====================================  ==========  ====================================
field      meaning                               unit        source
=========  ====================================  ==========  ====================================
m1         column (joint 1 link) mass            kg          Table 1
m2         carriage (joint 2 link) mass          kg          Table 1
m3         arm (joint 3 link) mass               kg          Table 1
l1         column radius (Table 1's l1)          m           Table 1; read as the radius of a
                                                             solid cylinder (docs, *Corrections* §1)
l2         column height                         m           Table 1
l3         arm length                            m           Table 1
I3         arm's inertia about the vertical      kg m²       Table 1 ("I3 = 1"), about its own
           axis through its centre of mass                   centre of mass (docs, *Corrections* §1)
c3         tip-to-centre-of-mass distance        m           assumption: l3/2, a uniform arm
g          gravitational acceleration            m/s²        paper, Section II (9.8)
payload    point mass carried at the tool tip    kg          ours; 0 by default
viscous    viscous friction per joint            N·m·s/rad,  ours (paper's F(q) is unspecified)
                                                 N·s/m
coulomb    Coulomb friction level per joint      N·m, N      ours; smoothed by tanh(q̇/v_coulomb)
v_coulomb  Coulomb smoothing velocity            rad/s, m/s  ours
q_min/max  joint limits                          rad, m      stated defaults (docs, *Choices* §1)
stop_k     end stops at the joint limits: a      N·m/rad,    ours; 0 by default (no end stops:
           one-sided spring-damper beyond q_min  N/m;        the plant passes through its
stop_c     and q_max (cyltrack.sim.engine's      N·m·s/rad,  limits, and the run records each
           ``end_stop_force``); the fields       N·s/m       excursion as a joint-limit event)
           ``stop_stiffness``, ``stop_damping``
tau_max    actuator limits per joint             N·m, N      stated defaults, ~1.5-2x the peak
                                                             loads of the physical sinusoid
                                                             (66 N·m, 572 N, 141 N)
=========  ====================================  ==========  ====================================

Derived: I1 = ½ m1 l1² and I2 = ½ m2 l1² (column and carriage as solid cylinders of radius l1, both
turning with θ1), J0 = I1 + I2 + I3. The tip datum: q3 is the radial distance of the arm's tip from
the vertical axis, so the arm's centre of mass is at radius q3 − c3.

``pack()`` gives the flat float64 array the compiled kernels read; its layout is ``P_*`` below and
is written nowhere else.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields

import numpy as np

from cyltrack import validation as v
from cyltrack.validation import FloatArray

# Layout of the packed parameter vector (read by cyltrack.model.dynamics kernels).
P_M1, P_M2, P_M3, P_J0, P_C3, P_G, P_MP = 0, 1, 2, 3, 4, 5, 6
P_VISC = 7  # 7, 8, 9
P_COUL = 10  # 10, 11, 12
P_VC = 13
P_SIZE = 14


@dataclass(frozen=True)
class ArmParameters:
    """Masses, lengths and assumptions of the cylindrical arm (see the module table)."""

    m1: float = 36.367405
    m2: float = 12.632222
    m3: float = 23.735183
    l1: float = 0.05
    l2: float = 0.79
    l3: float = 0.9
    I3: float = 1.0
    c3: float = 0.45
    g: float = 9.8
    payload: float = 0.0
    viscous: tuple[float, float, float] = (0.0, 0.0, 0.0)
    coulomb: tuple[float, float, float] = (0.0, 0.0, 0.0)
    v_coulomb: float = 0.01
    q_min: tuple[float, float, float] = (-np.pi, 0.05, 0.30)
    q_max: tuple[float, float, float] = (np.pi, 0.70, 0.90)
    tau_max: tuple[float, float, float] = (100.0, 1000.0, 300.0)
    stop_stiffness: tuple[float, float, float] = (0.0, 0.0, 0.0)
    stop_damping: tuple[float, float, float] = (0.0, 0.0, 0.0)
    _packed: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._validate(None)

    def _validate(self, changed: frozenset[str] | None) -> None:
        # every field (changed None), or only those changed from a valid set (:meth:`replace`:
        # a Monte Carlo sweep derives one plant per rollout); then the packed vector
        def check(*names: str) -> bool:
            return changed is None or not changed.isdisjoint(names)

        for name in ("m1", "m2", "m3", "l1", "l2", "l3", "I3", "g", "v_coulomb"):
            if check(name):
                object.__setattr__(self, name, v.positive(name, getattr(self, name)))
        for name in ("c3", "payload"):
            if check(name):
                object.__setattr__(self, name, v.nonnegative(name, getattr(self, name)))
        if check("c3", "l3") and self.c3 > self.l3:
            raise ValueError(f"c3: must be <= l3 = {self.l3} (the centre of mass lies on the arm)"
                             f", got {self.c3}")
        for name in ("viscous", "coulomb"):
            if check(name):
                object.__setattr__(self, name, v.triple(name, getattr(self, name), lower=0.0))
        # the end stops are the engine's input, not the packed model's: a law's nominal model
        # (and its cost) is the same with or without them
        for name in ("stop_stiffness", "stop_damping"):
            if check(name):
                object.__setattr__(self, name, v.triple(name, getattr(self, name), lower=0.0))
        if check("tau_max"):
            object.__setattr__(self, "tau_max", v.triple("tau_max", self.tau_max, lower=0.0,
                                                         strict=True))
        if check("q_min", "q_max"):
            lo = v.triple("q_min", self.q_min)
            hi = v.triple("q_max", self.q_max)
            for i in range(3):
                if lo[i] >= hi[i]:
                    raise ValueError(f"q_min/q_max: joint {i + 1} needs q_min < q_max, "
                                     f"got {lo[i]} >= {hi[i]}")
            object.__setattr__(self, "q_min", lo)
            object.__setattr__(self, "q_max", hi)
        p = np.zeros(P_SIZE)
        p[P_M1], p[P_M2], p[P_M3] = self.m1, self.m2, self.m3
        p[P_J0], p[P_C3], p[P_G], p[P_MP] = self.J0, self.c3, self.g, self.payload
        p[P_VISC:P_VISC + 3] = self.viscous
        p[P_COUL:P_COUL + 3] = self.coulomb
        p[P_VC] = self.v_coulomb
        p.flags.writeable = False
        object.__setattr__(self, "_packed", p)

    @property
    def has_end_stops(self) -> bool:
        """Whether the plant has an end stop on some joint (a non-zero stiffness or damping)."""
        return any(x != 0.0 for x in (*self.stop_stiffness, *self.stop_damping))

    @property
    def I1(self) -> float:
        """Column inertia about the vertical axis, ½ m1 l1² (solid cylinder), kg·m²."""
        return 0.5 * self.m1 * self.l1**2

    @property
    def I2(self) -> float:
        """Carriage inertia about the vertical axis, ½ m2 l1² (solid cylinder), kg·m²."""
        return 0.5 * self.m2 * self.l1**2

    @property
    def J0(self) -> float:
        """Inertia about the vertical axis that does not depend on q: I1 + I2 + I3, kg·m²."""
        return self.I1 + self.I2 + self.I3

    def pack(self) -> FloatArray:
        """The flat, read-only float64 parameter vector the kernels take (layout ``P_*``)."""
        return self._packed

    def replace(self, **changes: object) -> ArmParameters:
        """A copy with ``changes``; unknown names raise ``ValueError`` naming them."""
        known = {f.name for f in fields(self) if f.init}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise ValueError(f"ArmParameters: unknown field(s) {unknown}; known: {sorted(known)}")
        # a copy with the changed fields set, and only those validated: the others are valid
        # already (what dataclasses.replace gives, with the same errors, in a third of the time)
        out = object.__new__(type(self))
        out.__dict__.update(self.__dict__)
        for name, value in changes.items():
            object.__setattr__(out, name, value)
        out._validate(frozenset(changes))
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, object]) -> ArmParameters:
        """Build from a mapping of field names to values, rejecting unknown keys by name."""
        if not isinstance(data, Mapping):
            raise ValueError(f"data: expected a mapping of field names to values, "
                             f"got {type(data).__name__}")
        bad = [k for k in data if not isinstance(k, str)]
        if bad:
            raise ValueError(f"data: keys must be field names (str), got {bad[0]!r}")
        return cls().replace(**data)
