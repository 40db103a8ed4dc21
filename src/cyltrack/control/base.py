"""What every controller is: frozen gains, an explicit initial state, and one compiled law.

A :class:`Controller` carries no mutable state of its own: the simulator asks it for the initial
``state`` array (given the nominal model), passes that array to the law every period, and keeps
the law's ``diag`` outputs under the names in ``diag_names``.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from cyltrack.control.abi import abi_compiled, aligned_vector, constants_at
from cyltrack.model.params import ArmParameters
from cyltrack.validation import ArgumentTypeError, FloatArray, within

if TYPE_CHECKING:
    from cyltrack.control.sampled import SampledDataRecord

#: a per-joint gain (θ1, q2, q3)
Triple = tuple[float, float, float]

#: the kinds of gain field, from its annotation: the slots each takes in ``pack()``
WIDTH = {"triple": 3, "float": 1, "int": 1, "flag": 1, "choice": 1}


_KINDS: dict[type, dict[str, str]] = {}


def _kinds(cls: type[Gains]) -> dict[str, str]:
    """field → kind ("triple", "float", "int", "flag" or "choice") of a gains dataclass.

    From the annotations (resolved in the class's module, so ``Triple`` is a tuple): a field in
    ``_choices`` is a choice, a tuple a per-joint triple, ``int`` an integer, ``bool`` a flag,
    anything else a float.
    """
    if cls in _KINDS:
        return _KINDS[cls]
    hints = typing.get_type_hints(cls)
    kinds = {}
    for f in fields(cls):
        hint = hints.get(f.name)
        if f.name in cls._choices:
            kinds[f.name] = "choice"
        elif hint is bool:
            kinds[f.name] = "flag"
        elif hint is int:
            kinds[f.name] = "int"
        elif typing.get_origin(hint) is tuple:
            kinds[f.name] = "triple"
        else:
            kinds[f.name] = "float"
    _KINDS[cls] = kinds
    return kinds


def _slots(cls: type[Gains]) -> dict[str, tuple[int, int]]:
    """field → (offset, width) in ``cls.pack()``: the fields in declaration order."""
    out, at = {}, 0
    for name, kind in _kinds(cls).items():
        out[name] = (at, WIDTH[kind])
        at += WIDTH[kind]
    return out


@dataclass(frozen=True)
class Gains:
    """Base for frozen gain sets: per-joint gains are 3-tuples, scalars floats, counts ``int``,
    on/off switches ``bool``, choices strings.

    Subclasses list their fields; ``_nonnegative`` / ``_positive`` name the fields checked.
    ``pack()`` flattens the fields in declaration order into float64 (a per-joint field takes 3
    slots, any other 1; a choice is packed as its index, a flag as 0 or 1): the layout is the
    field order, once, and a compiled law reads it at offsets :meth:`offsets` derives from the
    fields, never at numbers of its own.
    """

    _positive: ClassVar[tuple[str, ...]] = ()
    _nonnegative: ClassVar[tuple[str, ...]] = ()
    #: string-valued fields and their allowed values; packed as the value's index
    _choices: ClassVar[dict[str, tuple[str, ...]]] = {}
    #: integer fields bounded by an entry of :data:`cyltrack.validation.LIMITS`
    _limits: ClassVar[dict[str, str]] = {}

    def __post_init__(self) -> None:
        kinds = _kinds(type(self))
        for f in fields(self):
            where = f"{type(self).__name__}.{f.name}"
            val = getattr(self, f.name)
            kind = kinds[f.name]
            if kind == "choice":
                if val not in self._choices[f.name]:
                    raise ValueError(f"{where}: must be one of {list(self._choices[f.name])}, "
                                     f"got {val!r}")
                continue
            if kind == "flag":
                # 0 and 1 too: what a TOML number or an older describe() (a float) gives
                if isinstance(val, bool | np.bool_) or (
                        isinstance(val, int | float | np.integer | np.floating) and val in (0, 1)):
                    object.__setattr__(self, f.name, bool(val))
                    continue
                raise ArgumentTypeError(f"{where}: expected true or false (or 1 / 0), got "
                                        f"{val!r}")
            if kind == "int":
                if (isinstance(val, bool | np.bool_)
                        or not isinstance(val, int | float | np.integer | np.floating)
                        or not float(val).is_integer()):
                    raise ArgumentTypeError(f"{where}: expected a whole number, got {val!r}")
                within("integer", where, abs(float(val)))
                if f.name in self._limits:
                    within(self._limits[f.name], where, float(val))
                val = int(val)
                object.__setattr__(self, f.name, val)
            per_joint = kind == "triple"
            want = "3 per-joint numbers (or one for all)" if per_joint else "a number"
            # a bool is not a gain value: True would pass as 1.0, and for a per-joint field
            # as a scalar that changes the packed layout
            if isinstance(val, bool | np.bool_) or (
                    per_joint and isinstance(val, tuple | list)
                    and any(isinstance(x, bool | np.bool_) for x in val)):
                raise ArgumentTypeError(f"{where}: expected {want}, got {val!r}")
            try:
                arr = np.asarray(val, dtype=np.float64) if not isinstance(val, str) else None
            except (TypeError, ValueError):
                arr = None
            if per_joint and arr is not None and arr.ndim == 0:
                arr = np.full(3, float(arr))  # one number for every joint
            if arr is None or arr.ndim != (1 if per_joint else 0) or (
                    per_joint and arr.shape[0] != 3):
                raise ArgumentTypeError(f"{where}: expected {want}, got {val!r}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{where}: must be finite, got {val!r}")
            if f.name in self._positive and np.any(arr <= 0):
                raise ValueError(f"{where}: must be > 0, got {val!r}")
            if f.name in self._nonnegative and np.any(arr < 0):
                raise ValueError(f"{where}: must be >= 0, got {val!r}")
            if kind == "int":
                continue
            if arr.ndim == 1:
                object.__setattr__(self, f.name, tuple(float(x) for x in arr))
            else:
                object.__setattr__(self, f.name, float(arr))

    @classmethod
    def offsets(cls, *names: str) -> tuple[int, ...]:
        """The offsets in ``pack()`` of the fields ``names``, in that order. A law module takes
        its constants from here (``G_LAM, G_K = SMCGains.offsets("lam", "k")``), so a kernel's
        ``gains[G_K + 1]`` is k's second joint whatever fields come before it."""
        slots = _slots(cls)
        for name in names:
            if name not in slots:
                raise ValueError(f"{cls.__name__}: no gain field {name!r}; known: "
                                 f"{list(slots)}")
        return tuple(slots[name][0] for name in names)

    @classmethod
    def packed_size(cls) -> int:
        """The length of ``pack()``: n_g of the law ABI."""
        return sum(width for _, width in _slots(cls).values())

    def pack(self) -> FloatArray:
        """The gains as the float64 vector a law reads (layout: :meth:`offsets`)."""
        parts = [np.atleast_1d(np.asarray(
            self._choices[f.name].index(getattr(self, f.name)) if f.name in self._choices
            else getattr(self, f.name), dtype=np.float64)) for f in fields(self)]
        return np.ascontiguousarray(np.concatenate(parts)) if parts else np.zeros(0)

    def as_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Gains:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"{cls.__name__}: unknown gain(s) {unknown}; known: {sorted(known)}")
        return cls(**data)

    def replace(self, **changes: Any) -> Gains:
        return type(self).from_dict({**self.as_dict(), **changes})


class _CompiledLaw:
    """A controller class's ``law``: the law, compiled to the ABI on first access
    (:func:`~cyltrack.control.abi.abi_compiled`), from the class or from an instance alike."""

    def __init__(self, law: Any) -> None:
        self.law = law

    def __get__(self, obj: object, owner: type | None = None) -> Any:
        return abi_compiled(self.law)


class Controller:
    """A control law bound to its gains.

    Subclasses set ``name``, ``gains_type``, ``law`` (a function made a law with
    :func:`cyltrack.control.abi.compile_law`, as ``staticmethod(fn)`` or plainly),
    ``diag_names``, and override :meth:`initial_state` when the law has memory. Reading
    ``law``, from the class or an instance, gives it compiled to the law signature (the first
    read compiles it or loads it from the disk cache), as the simulator passes it.
    """

    name: ClassVar[str] = "controller"
    gains_type: ClassVar[type[Gains]] = Gains
    diag_names: ClassVar[tuple[str, ...]] = ()
    law: ClassVar[Any] = None
    #: "corrected" or "printed" for laws on the sliding surface s = ė + λe (λ the gain "lam"),
    #: so a run can report the true lumped uncertainty Δ (cyltrack.sim.uncertainty); else None
    delta_form: ClassVar[str | None] = None
    #: the gain fields ``cyltrack tune`` and ``cyltrack benchmark`` search, each per joint and
    #: log-uniform around its default (:mod:`cyltrack.sweep.tuning`): a law of your own declares
    #: its search space here, e.g. ``tuned = ("kp", "kd")``; cyltrack's own laws list theirs in
    #: :data:`cyltrack.sweep.tuning.SEARCH_SPACES`
    tuned: ClassVar[tuple[str, ...]] = ()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        law = cls.__dict__.get("law")
        if isinstance(law, staticmethod):
            law = law.__func__
        if law is not None and not isinstance(law, _CompiledLaw):
            cls.law = _CompiledLaw(law)

    def __init__(self, gains: Gains | None = None, **overrides: Any) -> None:
        base = gains if gains is not None else self.gains_type()
        if not isinstance(base, self.gains_type):
            raise ValueError(f"gains: expected {self.gains_type.__name__}, "
                             f"got {type(base).__name__}")
        self.gains = base.replace(**overrides) if overrides else base

    def __setattr__(self, name: str, value: object) -> None:
        if name != "gains" or "gains" in self.__dict__:
            raise AttributeError(f"{type(self).__name__} is immutable; build a new one ({name})")
        object.__setattr__(self, name, value)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.gains!r})"

    def initial_state(self, model: ArmParameters, dt: float) -> FloatArray:
        """The law's memory at t = 0 (empty for memoryless laws)."""
        return np.zeros(0)

    def constants(self) -> FloatArray:
        """Constants the law reads after its packed gains, the same for every lane (ASMC-NN:
        its network's centres; FSMC: its rule base); empty by default. Stored once in
        :meth:`law_gains`, not in each lane's state: a batch's lanes share one copy."""
        return np.zeros(0)

    def law_gains(self) -> FloatArray:
        """The gains vector the law is called with (``gains`` of the ABI): ``gains.pack()``,
        then, when there are any, :meth:`constants` from the next cache line on
        (:func:`~cyltrack.control.abi.constants_at`; the padding is 0), in a vector that starts
        on a cache line."""
        packed = self.gains.pack()
        extra = np.asarray(self.constants(), dtype=np.float64)
        if not extra.size:
            return packed
        at = constants_at(packed.shape[0])
        out = aligned_vector(at + extra.shape[0])
        out[:packed.shape[0]] = packed
        out[packed.shape[0]:at] = 0.0
        out[at:] = extra
        return out

    def for_run(self, t: FloatArray, q_d: FloatArray, qd_d: FloatArray,
                nominal: Any = None) -> Controller:
        """The controller as it runs on a reference sampled on the run's grid ``t`` (``q_d``,
        ``qd_d``: N × 3), for a law whose settings come from the run (e.g. ASMC-NN's input
        scales); ``nominal`` is the run's nominal arm, or None where it is not known. The
        simulator calls it before a run, and that controller runs and is recorded in the
        result's config. Default: this controller."""
        return self

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "gains": dataclasses.asdict(self.gains)}

    def sampled_data_check(self, nominal: ArmParameters, dt: float, *,
                           q_min: Sequence[float] | None = None,
                           q_max: Sequence[float] | None = None) -> list[SampledDataRecord]:
        """Per joint, the law's discrete-time stability number at the control period ``dt``
        over the workspace box [q_min, q_max] (default: ``nominal``'s limits), with the bound it
        must stay under (:mod:`cyltrack.control.sampled`). ``simulate`` and ``simulate_batch``
        call it before a run, keep the records in ``config["sampled_data"]`` and warn
        (:class:`~cyltrack.control.sampled.SampledDataWarning`) for each over its bound.
        Empty here: a law with no such number (a user's own law, unless it says)."""
        return []


class SwitchingController(Controller):
    """A law of the SMC family: its sampled-data number is the switching one, dt·(K_D + K
    sw'(0))/min M̂_jj per joint, bound 2 (:func:`cyltrack.control.sampled.switching_records`),
    read from its gains: ``kd`` (none for the printed laws: 0), the gain named
    :attr:`switch_gain`, ``eps``, ``switch`` and ``discretisation`` (none: explicit).

    ASMC-NN's τ_NN is left out: it depends on s through the learned weights, with no slope
    fixed in advance. For the printed laws (no K_D) the number is the corrected laws' one; with
    the printed sign their sampled loop is s⁺ = (1 + dt·g/M) s, unstable at any period whatever
    the number says."""

    #: the gains field that multiplies the switching function (the adaptive law: its ceiling)
    switch_gain: ClassVar[str] = "k"

    def sampled_data_check(self, nominal: ArmParameters, dt: float, *,
                           q_min: Sequence[float] | None = None,
                           q_max: Sequence[float] | None = None) -> list[SampledDataRecord]:
        from cyltrack.control import sampled

        g = self.gains
        return sampled.switching_records(
            self.name, nominal, dt, kd=getattr(g, "kd", (0.0, 0.0, 0.0)),
            k=getattr(g, self.switch_gain), eps=g.eps, switch=g.switch,  # type: ignore[attr-defined]
            implicit=getattr(g, "discretisation", "explicit") == "implicit",
            q_min=q_min, q_max=q_max)
