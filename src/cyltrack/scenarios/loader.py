"""Scenario files → validated :class:`Scenario` objects, and the registry of shipped files.

A file is read with :mod:`tomllib`, validated by :class:`~cyltrack.scenarios.schema.ScenarioFile`,
then built into the objects a run takes (reference, plant and model arms, disturbances, noise).
Any problem — TOML syntax, an unknown key, a wrong type, NaN, a value out of range, a cross-field
rule — raises one :class:`ScenarioError` whose message names the file, the key as a dotted path
(``disturbance[0].end``) and the constraint::

    paper/disturbance@1.toml: disturbance[0].end: must be after onset = 0.5, got 0.2

and nothing runs (building a scenario draws no random numbers and simulates nothing).
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from pydantic import ValidationError

from cyltrack import control, validation
from cyltrack import reference as ref_mod
from cyltrack.control.base import Controller
from cyltrack.model.arm import CylindricalArm
from cyltrack.model.params import ArmParameters
from cyltrack.reference import Reference
from cyltrack.scenarios import schema
from cyltrack.sim.disturbance import (
    BandLimitedNoise,
    Disturbance,
    MeasurementNoise,
    Pulse,
    Ramp,
    Sine,
    Step,
)
from cyltrack.sim.result import Result
from cyltrack.sim.simulate import (
    Prepared,
    check_size,
    multisine_terms,
    prepare,
    run_prepared,
    simulate,
)
from cyltrack.stats import RESOLUTION

T = TypeVar("T")

#: shipped files: ``<group>/<name>@<version>.toml`` under the package's data directory
DATA = ("data", "scenarios")
ID_PATTERN = re.compile(r"^[a-z0-9][a-z0-9_-]*(/[a-z0-9][a-z0-9_-]*)*@[1-9][0-9]*$")


class ScenarioError(ValueError):
    """A scenario file or id is invalid. ``source`` is the file (or ``"scenario"`` for an id),
    ``key`` the dotted path of the offending key (``""`` for the whole file), ``constraint`` what
    it must satisfy."""

    def __init__(self, source: str, key: str, constraint: str) -> None:
        self.source, self.key, self.constraint = source, key, constraint
        super().__init__(f"{source}: {key}: {constraint}" if key else f"{source}: {constraint}")


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: everything a run needs, in the objects ``simulate`` takes.

    ``model`` is the controllers' nominal arm, ``plant`` the true one; ``disturbance`` is a tuple
    (or None); ``metrics_window`` (t0, t1) s or None; ``vary`` the raw ``[vary]`` table for
    :mod:`cyltrack.sweep` (or None); ``controllers`` the scenario's default controller names (or
    None: the command's default); ``gains`` gain overrides per controller name;
    ``tuning_*`` the ``[tuning]`` table (the default bounds of tuning and the benchmark).
    """

    id: str
    description: str
    reference: Reference
    duration: float
    q0: tuple[float, float, float] | None = None
    plant: CylindricalArm = field(default_factory=CylindricalArm)
    model: CylindricalArm = field(default_factory=CylindricalArm)
    disturbance: tuple[Disturbance, ...] | None = None
    metrics_window: tuple[float, float] | None = None
    qd0: tuple[float, float, float] | None = None
    dt_control: float = 1e-3
    substeps: int = 1
    noise: MeasurementNoise | None = None
    saturation: str | tuple[float, float, float] | None = None
    seed: int = 0
    bounds: dict[str, float] | None = None
    metrics_band: float = 0.02
    metrics_atol: float = 0.0
    metrics_resolution: tuple[float, float, float] = RESOLUTION
    tuning_peak_from: float = 0.0
    tuning_actuator_limits: bool = True
    tuning_joint_limits: bool = True
    controllers: tuple[str, ...] | None = None
    gains: dict[str, dict[str, Any]] = field(default_factory=dict)
    vary: dict[str, Any] | None = None
    source: str | None = None

    def run_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :func:`cyltrack.simulate` (all but plant, controller, reference
        and duration)."""
        return {"q0": self.q0, "qd0": self.qd0, "nominal": self.model,
                "disturbance": self.disturbance, "dt_control": self.dt_control,
                "substeps": self.substeps, "noise": self.noise, "saturation": self.saturation,
                "seed": self.seed, "bounds": self.bounds}

    def controller(self, name: str) -> Controller:
        """Controller ``name`` with this scenario's gain overrides (if any)."""
        return control.make(name, **self.gains.get(name, {}))

    def simulate(self, name: str, prepared: Prepared | None = None) -> Result:
        """One rollout of controller ``name`` on this scenario; ``prepared`` is its run as
        :meth:`check` prepared it (returned there), so that a checked run is not prepared
        again (None: prepare it here)."""
        if prepared is None:
            return simulate(self.plant, self.controller(name), self.reference, self.duration,
                            **self.run_kwargs())
        if not isinstance(prepared, Prepared):
            raise TypeError(f"prepared: expected a Prepared run (from Scenario.check) or None, "
                            f"got {type(prepared).__name__}")
        return run_prepared(self.plant, self.controller(name), self.model, prepared)

    def metrics(self, res: Result) -> dict[str, Any]:
        """Per-joint metrics of ``res`` over the scenario's window (the whole run where the run is
        shorter than the window: a shortened or diverged run)."""
        return res.metrics(window=self.score_window(res), band=self.metrics_band,
                           atol=self.metrics_atol)

    def score_window(self, res: Result) -> tuple[float, float] | None:
        """The window :meth:`metrics` scores ``res`` over: ``metrics_window``, or None (the
        whole run) where it has none or the run ends before it does (shortened or diverged).
        The one definition of the score window; ``cyltrack.sweep`` gives the batch engine its
        start by the same rule (:func:`cyltrack.sweep.montecarlo.window_start`; the batch
        keeps no end: its runs end where the window does or later)."""
        win = self.metrics_window
        if win is not None and res.t[-1] < win[1] - 1e-9:
            return None
        return win

    def check(self, controllers: Sequence[str]) -> dict[str, Prepared]:
        """Every check a run of this scenario with ``controllers`` makes, without running it:
        the controllers and their gains, the reference, disturbances and noise sampled on the
        control grid, each law's set-up for the run (:func:`cyltrack.sim.simulate.prepare`).
        Returns each controller's prepared run (for :meth:`simulate`). Raises
        :class:`ScenarioError`."""
        source = self.source or self.id
        out: dict[str, Prepared] = {}
        for i, name in enumerate(controllers):
            if not _known(name):
                raise ScenarioError(source, f"controllers[{i}]", f"unknown controller {name!r}; "
                                    f"known: {sorted(control.names())} or 'module:Class'")
            ctrl = _build(source, f"gains.{name}", lambda n=name: self.controller(n))  # type: ignore[misc]
            out[name] = _build(source, "", lambda c=ctrl: prepare(  # type: ignore[misc]
                self.plant, c, self.reference, self.duration, **self.run_kwargs()),
                _RUN_KEYS)
        return out

    def with_duration(self, duration: float) -> Scenario:
        """The same scenario run for ``duration`` s (e.g. a quick look); a metrics window that no
        longer fits is dropped."""
        _check_grid(self.source or self.id, duration, self.dt_control)
        win = self.metrics_window
        if win is not None and win[1] > duration + 1e-9:
            win = None
        return dataclasses.replace(self, duration=float(duration), metrics_window=win)


#: the keys of a scenario file a run's ValueError ("key: ...") can name
_RUN_KEYS = {"reference", "duration", "dt_control", "substeps", "q0", "qd0", "seed", "noise",
             "saturation", "bounds", "disturbance"}


# -- error messages ------------------------------------------------------------------------------

def _dotted(loc: tuple[Any, ...], raw: Any) -> str:
    """A pydantic error location as a dotted path, following the raw data so that union-member
    tags (``'constant'``, ``'float'``, ``'list[float]'``) that are not keys of the file drop out."""
    parts: list[str] = []
    node = raw
    for n, item in enumerate(loc):
        if isinstance(item, int) and isinstance(node, list) and 0 <= item < len(node):
            parts.append(f"[{item}]")
            node = node[item]
        elif isinstance(item, str) and isinstance(node, Mapping) and (
                item in node or n == len(loc) - 1):  # the last item may be a missing key
            parts.append(("." if parts else "") + item)
            node = node.get(item)
        # else: a union member's tag ('constant', 'float', ...), not a key of the file
    return "".join(parts)


_MESSAGES = {
    "extra_forbidden": "unknown key (see `cyltrack scenarios --schema` for the format)",
    "missing": "required key is missing",
    "union_tag_not_found": "required key 'kind' is missing",
}


def _constraint(err: Mapping[str, Any]) -> str:
    kind = err["type"]
    if kind in _MESSAGES:
        return _MESSAGES[kind]
    if kind == "union_tag_invalid":  # the input is the whole table: the message names the tag
        return str(err["msg"])[0].lower() + str(err["msg"])[1:]
    msg = str(err["msg"])
    msg = msg[0].lower() + msg[1:] if msg else msg
    if kind == "finite_number":
        msg = "must be finite (NaN and ±inf are not allowed)"
    return f"{msg} (got {err['input']!r})" if "input" in err else msg


def _from_validation(source: str, exc: ValidationError, raw: Mapping[str, Any]) -> ScenarioError:
    errors = exc.errors()
    first = errors[0]
    key = _dotted(tuple(first["loc"]), raw)
    if first["type"] in ("union_tag_invalid", "union_tag_not_found"):
        key = (key + ".kind") if key else "kind"
    # a value that matches no member of a union gives one error per member: say all of them
    same = [e for e in errors if _dotted(tuple(e["loc"]), raw) == key
            and e["type"] not in ("union_tag_invalid", "union_tag_not_found")]
    texts = list(dict.fromkeys(_constraint(e) for e in (same or [first])))
    return ScenarioError(source, key, " or ".join(texts))


def _build(source: str, key: str, fn: Callable[[], T], known: set[str] | None = None) -> T:
    """Run a constructor; its ``ValueError("name: constraint")`` becomes a ScenarioError at
    ``key.name`` when ``name`` is one of ``known`` (else at ``key``, message kept whole)."""
    try:
        return fn()
    except ScenarioError:
        raise
    except ValueError as exc:
        msg = str(exc)
        head, sep, rest = msg.partition(": ")
        name = head.rsplit(".", 1)[-1]
        if sep and known is not None and name in known:
            return _raise(source, f"{key}.{name}" if key else name, rest)
        return _raise(source, key, msg)


def _raise(source: str, key: str, constraint: str) -> Any:
    raise ScenarioError(source, key, constraint)


def _check_grid(source: str, duration: float, dt: float) -> int:
    """The run's periods; over the limit or not a whole multiple: ScenarioError at duration."""
    try:
        return validation.periods(duration, dt)
    except ValueError as exc:
        head, _, rest = str(exc).partition(": ")
        raise ScenarioError(source, "duration", rest if head == "duration" else str(exc)
                            ) from None


def _check_size(source: str, spec: schema.ScenarioFile, n: int, reference: Reference,
                dist: tuple[Disturbance, ...]) -> None:
    """The resource limits (:data:`cyltrack.validation.LIMITS`) of a run of this scenario, each
    at the key to change, before anything is sampled."""
    def at(key: str, fn: Callable[[], None]) -> None:
        try:
            fn()
        except ValueError as exc:
            raise ScenarioError(source, key, str(exc)) from None

    at("substeps", lambda: validation.within("integration", "periods × substeps",
                                             n * spec.substeps))
    at("reference", lambda: validation.within(
        "terms", "sinusoid evaluations of the reference", multisine_terms(reference, None,
                                                                          n + 1)[0]))
    for i, d in enumerate(dist):
        at(f"disturbance[{i}]", lambda d=d: validation.within(  # type: ignore[misc]
            "terms", "sinusoid evaluations of the noise", multisine_terms(None, d, n + 1)[0]))
    at("duration", lambda: check_size(n + 1, spec.substeps, noise=spec.noise is not None,
                                      reference=reference, disturbance=dist or None))


def _check_vary(source: str, node: Any, path: str) -> None:
    if isinstance(node, Mapping):
        for k, v in node.items():
            _check_vary(source, v, f"{path}.{k}")
    elif isinstance(node, list):
        for i, v in enumerate(node):
            if isinstance(v, Mapping | list):
                raise ScenarioError(source, f"{path}[{i}]", "an array in [vary] holds numbers, "
                                    "strings or booleans only")
            _check_vary(source, v, f"{path}[{i}]")
    elif isinstance(node, float):
        if not math.isfinite(node):
            raise ScenarioError(source, path, "must be finite (NaN and ±inf are not allowed)")
    elif not isinstance(node, int | str | bool):
        raise ScenarioError(source, path, f"must be a table, number, string, boolean or array "
                                          f"of those, got {type(node).__name__}")


# -- building --------------------------------------------------------------------------------------

_ARM_FIELDS = {f.name for f in dataclasses.fields(ArmParameters) if f.init}
_SCALED = ("m1", "m2", "m3", "I3")


def _arm(source: str, key: str, spec: schema.ArmSpec) -> CylindricalArm:
    changes = spec.model_dump(exclude_none=True)
    scale = changes.pop("mass_scale", None)
    changes = {k: tuple(v) if isinstance(v, list) else v for k, v in changes.items()}
    params = _build(source, key, lambda: ArmParameters().replace(**changes), _ARM_FIELDS)
    if scale is not None:
        params = params.replace(**{n: getattr(params, n) * scale for n in _SCALED})
    return CylindricalArm(params)


_DIST = {"step": Step, "pulse": Pulse, "sine": Sine, "ramp": Ramp,
         "band-limited-noise": BandLimitedNoise}


def _disturbance(source: str, i: int, spec: Any) -> Disturbance:
    params = spec.model_dump()
    cls = _DIST[params.pop("kind")]
    return _build(source, f"disturbance[{i}]", lambda: cls(**params), set(params))


def _known(name: str) -> bool:
    try:
        control.resolve(name)
    except ValueError:
        return False
    return True


def build(spec: schema.ScenarioFile, scenario_id: str, source: str) -> Scenario:
    """A :class:`Scenario` from a validated file; cross-field rules raise ScenarioError."""
    n = _check_grid(source, spec.duration, spec.dt_control)
    _build(source, "", lambda: validation.integer("substeps", spec.substeps, minimum=1,
                                                  limit="substeps"), {"substeps"})
    rp = spec.reference.model_dump(exclude_none=True)
    kind = rp.pop("kind")
    reference = _build(source, "reference", lambda: ref_mod.make(kind, **rp), set(rp))
    window = None
    if spec.metrics.window is not None:
        t0, t1 = spec.metrics.window
        if not t0 < t1 <= spec.duration:
            raise ScenarioError(source, "metrics.window", f"must satisfy 0 <= t0 < t1 <= duration"
                                f" = {spec.duration} s, got [{t0}, {t1}]")
        window = (float(t0), float(t1))
    ctrls = None
    if spec.controllers is not None:
        for i, name in enumerate(spec.controllers):
            if not _known(name):
                raise ScenarioError(source, f"controllers[{i}]", f"unknown controller {name!r}; "
                                    f"known: {sorted(control.names())} or 'module:Class'")
        ctrls = tuple(spec.controllers)
    gains: dict[str, dict[str, Any]] = {}
    for name, table in spec.gains.items():
        if not _known(name):
            raise ScenarioError(source, f"gains.{name}", f"unknown controller; known: "
                                f"{sorted(control.names())} or 'module:Class'")
        g = {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()}
        _build(source, f"gains.{name}", _maker(name, g), set(g))
        gains[name] = g
    if spec.vary is not None:
        _check_vary(source, spec.vary, "vary")
    if not spec.tuning.peak_from < spec.duration:
        raise ScenarioError(source, "tuning.peak_from", f"must be < duration = {spec.duration} "
                            f"s, got {spec.tuning.peak_from}")
    noise = None
    if spec.noise is not None:
        ns = spec.noise
        noise = MeasurementNoise(q_std=(ns.q_std[0], ns.q_std[1], ns.q_std[2]),
                                 qd_std=(ns.qd_std[0], ns.qd_std[1], ns.qd_std[2]))
    dist = tuple(_disturbance(source, i, d) for i, d in enumerate(spec.disturbance))
    _check_size(source, spec, n, reference, dist)
    sat = spec.saturation
    plant = _arm(source, "plant", spec.plant)
    within = (spec.within_limits if spec.within_limits is not None
              else scenario_id.split("/")[0] != "paper")
    if within:
        _check_within_limits(source, spec, reference, plant)
    return Scenario(
        id=scenario_id, description=spec.description, reference=reference,
        duration=spec.duration, q0=_triple(spec.q0), plant=plant,
        model=_arm(source, "model", spec.model), disturbance=dist or None,
        metrics_window=window, qd0=_triple(spec.qd0), dt_control=spec.dt_control,
        substeps=spec.substeps, noise=noise,
        saturation=sat if sat is None or isinstance(sat, str) else _triple(sat),
        seed=spec.seed,
        bounds=None if spec.bounds is None else spec.bounds.model_dump(exclude_none=True),
        metrics_band=spec.metrics.band, metrics_atol=spec.metrics.atol,
        metrics_resolution=(RESOLUTION if spec.metrics.resolution is None
                            else _triple(spec.metrics.resolution) or RESOLUTION),
        tuning_peak_from=spec.tuning.peak_from,
        tuning_actuator_limits=spec.tuning.actuator_limits,
        tuning_joint_limits=spec.tuning.joint_limits, controllers=ctrls,
        gains=gains, vary=spec.vary, source=source)


_JOINTS = (("θ1", "rad"), ("q2", "m"), ("q3", "m"))


def _check_within_limits(source: str, spec: schema.ScenarioFile, reference: Reference,
                         plant: CylindricalArm) -> None:
    """q0 and the reference on the control grid within the plant's joint limits (inclusive),
    else a ScenarioError naming the key, the joint, the value, the limits and the time."""
    lo, hi = np.asarray(plant.params.q_min), np.asarray(plant.params.q_max)

    def where(j: int) -> str:
        name, unit = _JOINTS[j]
        return (f"joint {j + 1} ({name}) outside the plant's joint limits "
                f"[{lo[j]:.6g}, {hi[j]:.6g}] {unit} (plant.q_min/q_max)")

    if spec.q0 is not None:
        q0 = np.asarray(spec.q0, dtype=np.float64)
        for j in range(3):
            if not lo[j] <= q0[j] <= hi[j]:
                raise ScenarioError(source, "q0", f"{where(j)}: got {q0[j]:.6g}; set "
                                    "within_limits = false to start beyond them")
    n = round(spec.duration / spec.dt_control)
    t = np.arange(n + 1, dtype=np.float64) * spec.dt_control
    qd = np.asarray(reference.sample(t)[0], dtype=np.float64)
    out = (qd < lo[None, :]) | (qd > hi[None, :])
    if out.any():
        k, j = (int(x) for x in np.argwhere(out)[0])
        raise ScenarioError(source, "reference", f"{where(j)}: reaches {qd[k, j]:.6g} at t = "
                            f"{t[k]:.6g} s; set within_limits = false to track it beyond them")


def _maker(name: str, gains: dict[str, Any]) -> Callable[[], Controller]:
    return lambda: control.make(name, **gains)


def _triple(x: list[float] | None) -> tuple[float, float, float] | None:
    return None if x is None else (float(x[0]), float(x[1]), float(x[2]))


def parse(text: str, scenario_id: str, source: str) -> Scenario:
    """Validate and build a scenario from TOML ``text``; ``source`` names it in messages."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(source, "", f"not valid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(source, "", "not a scenario: arrays or tables nested too deeply"
                            ) from None
    try:
        spec = schema.ScenarioFile.model_validate(raw)
    except ValidationError as exc:
        raise _from_validation(source, exc, raw) from None
    return build(spec, scenario_id, source)


def load(path: str | Path) -> Scenario:
    """A user's own scenario file. Its id is the file name without ``.toml``."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(str(p), "", f"cannot read the file: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(str(p), "", f"not UTF-8 text (a TOML file is UTF-8): byte "
                                        f"{exc.object[exc.start:exc.start + 1]!r} at offset "
                                        f"{exc.start}") from None
    return parse(text, p.name.removesuffix(".toml"), str(p))


# -- the shipped registry --------------------------------------------------------------------------

def _walk(node: Traversable, prefix: str) -> list[tuple[str, Traversable]]:
    out: list[tuple[str, Traversable]] = []
    for child in sorted(node.iterdir(), key=lambda c: c.name):
        if child.is_dir():
            out += _walk(child, f"{prefix}{child.name}/")
        elif child.name.endswith(".toml"):
            out.append((prefix + child.name.removesuffix(".toml"), child))
    return out


def shipped() -> dict[str, Scenario]:
    """Every scenario file shipped with the package, by id (``paper/constant@1``)."""
    root = resources.files("cyltrack").joinpath(*DATA)
    out: dict[str, Scenario] = {}
    for sid, file in _walk(root, ""):
        source = f"{sid}.toml"
        if not ID_PATTERN.match(sid):
            raise ScenarioError(source, "", "a shipped file is named <group>/<name>@<version>"
                                            ".toml (lower case, version an integer >= 1)")
        out[sid] = parse(file.read_text(encoding="utf-8"), sid, source)
    return out


def lookup(registry: Mapping[str, Scenario], scenario_id: str) -> Scenario:
    """``registry[id]``; an id without ``@version`` means the highest version shipped."""
    key = scenario_id.strip()
    if "@" not in key:
        versions = [k for k in registry if k.split("@")[0] == key]
        if versions:
            key = max(versions, key=lambda k: int(k.split("@")[1]))
    try:
        return registry[key]
    except KeyError:
        raise ScenarioError("scenario", "id", f"unknown id {scenario_id!r}; known: "
                                              f"{list(registry)}") from None
