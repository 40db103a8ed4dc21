"""The scenario file format: pydantic v2 models of one TOML file, with every constraint stated.

Every model forbids unknown keys, is strict about types (a string is never read as a number, a
float never as an integer, a boolean never as either; an integer is accepted where a real number
is asked) and rejects NaN and ±inf. Cross-field constraints (``duration`` a whole multiple of
``dt_control``, the metrics window inside the run, a disturbance's ``end`` after its ``onset``,
ArmParameters' own rules) are checked when the scenario is built
(:mod:`cyltrack.scenarios.loader`), with the same one-line message form.

Sizes (the run's periods, RK4 steps, multisine terms, noise sinusoids, harmonics, memory) are
bounded by :data:`cyltrack.validation.LIMITS`, checked when the scenario is built, each error at
the key to change.

Units: rad and m for positions (θ1, q2, q3), N·m and N for forces, s for times, Hz for
frequencies, kg for masses.

The JSON schema of the format is :func:`json_schema` (``cyltrack scenarios --schema``).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

Real = float
Triple = Annotated[list[float], Field(min_length=3, max_length=3,
                                      description="per joint (θ1, q2, q3)")]
NonNeg = Annotated[float, Field(ge=0.0)]
Pos = Annotated[float, Field(gt=0.0)]
NonNegTriple = Annotated[list[NonNeg], Field(min_length=3, max_length=3,
                                             description="per joint, each >= 0")]
PosTriple = Annotated[list[Pos], Field(min_length=3, max_length=3,
                                       description="per joint, each > 0")]
ScalarOrTriple = float | Triple
Joint = Annotated[int, Field(ge=1, le=3, description="joint number, 1-3 as in the paper")]


class Strict(BaseModel):
    """Base of every table: unknown keys rejected, strict types, no NaN/inf, immutable."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


# -- references (cyltrack.reference.make(kind, **params)) ---------------------------------------

class ConstantRef(Strict):
    """Set-point q_d = value (``cyltrack.reference.Constant``)."""

    kind: Literal["constant"]
    value: ScalarOrTriple


class SinusoidRef(Strict):
    """q_d = offset + amplitude·sin(2π·frequency·t + phase) (``cyltrack.reference.Sinusoid``)."""

    kind: Literal["sinusoid"]
    amplitude: ScalarOrTriple
    frequency: Pos | PosTriple
    offset: ScalarOrTriple = 0.0
    phase: ScalarOrTriple = 0.0


class UncertainRef(Strict):
    """Seeded band-limited random multisine (``cyltrack.reference.Uncertain``); an omitted key
    takes that class's default."""

    kind: Literal["uncertain"]
    seed: Annotated[int, Field(ge=0)]
    bandwidth: Pos | None = None
    amplitude: NonNeg | NonNegTriple | None = None
    offset: ScalarOrTriple | None = None
    n_harmonics: Annotated[int, Field(ge=1)] | None = None
    ramp_time: NonNeg | None = None


class QuinticRef(Strict):
    """Minimum-jerk move q0 → q1 over ``duration`` from ``start`` (``reference.Quintic``)."""

    kind: Literal["quintic"]
    q0: ScalarOrTriple
    q1: ScalarOrTriple
    duration: Pos
    start: float = 0.0


class ViaPointsRef(Strict):
    """Quintic spline through ``points`` (rows θ1, q2, q3) at ``times`` (``ViaPoints``)."""

    kind: Literal["via-points"]
    points: Annotated[list[Triple], Field(min_length=2)]
    times: Annotated[list[float], Field(min_length=2)]


ReferenceSpec = Annotated[ConstantRef | SinusoidRef | UncertainRef | QuinticRef | ViaPointsRef,
                          Field(discriminator="kind")]


# -- disturbances (cyltrack.sim.disturbance) -----------------------------------------------------

class _Window(Strict):
    onset: NonNeg = 0.0
    end: Pos | None = Field(default=None, description="omitted: to the end of the run")


class StepDist(_Window):
    """d_j = amplitude for onset <= t < end (``sim.Step``)."""

    kind: Literal["step"]
    joint: Joint
    amplitude: float


class PulseDist(_Window):
    """d_j = amplitude for onset <= t < onset + width (``sim.Pulse``)."""

    kind: Literal["pulse"]
    joint: Joint
    amplitude: float
    width: Pos


class SineDist(_Window):
    """d_j = amplitude·sin(2π·frequency·(t − onset) + phase) (``sim.Sine``)."""

    kind: Literal["sine"]
    joint: Joint
    amplitude: float
    frequency: Pos
    phase: float = 0.0


class RampDist(_Window):
    """d_j = slope·(t − onset) (``sim.Ramp``)."""

    kind: Literal["ramp"]
    joint: Joint
    slope: float


class NoiseDist(_Window):
    """Band-limited Gaussian force noise of standard deviation ``std`` (``sim.BandLimitedNoise``),
    drawn from the scenario's seed."""

    kind: Literal["band-limited-noise"]
    joint: Joint
    std: NonNeg
    bandwidth: Pos
    n: Annotated[int, Field(ge=1)] = 64


DisturbanceSpec = Annotated[StepDist | PulseDist | SineDist | RampDist | NoiseDist,
                            Field(discriminator="kind")]


# -- the arm, noise, limits, metrics ---------------------------------------------------------------

class ArmSpec(Strict):
    """Overrides of :class:`cyltrack.model.ArmParameters` (Table 1 plus stated assumptions); an
    omitted field keeps its Table 1 / default value. ``mass_scale`` then multiplies m1, m2, m3 and
    I3 (I1, I2 follow m1, m2), i.e. a relative mass error; the payload is not scaled."""

    m1: Pos | None = None
    m2: Pos | None = None
    m3: Pos | None = None
    l1: Pos | None = None
    l2: Pos | None = None
    l3: Pos | None = None
    I3: Pos | None = None
    c3: NonNeg | None = None
    g: Pos | None = None
    payload: NonNeg | None = Field(default=None, description="point mass at the tool tip, kg")
    viscous: NonNegTriple | None = None
    coulomb: NonNegTriple | None = None
    v_coulomb: Pos | None = None
    q_min: Triple | None = None
    q_max: Triple | None = None
    tau_max: PosTriple | None = None
    stop_stiffness: NonNegTriple | None = Field(
        default=None, description="end stops' stiffness at q_min/q_max, N·m/rad, N/m (0: none)")
    stop_damping: NonNegTriple | None = Field(
        default=None, description="end stops' damping, N·m·s/rad, N·s/m")
    mass_scale: Pos | None = Field(default=None,
                                   description="multiplies m1, m2, m3 and I3 after overrides")


class NoiseSpec(Strict):
    """White Gaussian measurement noise (``sim.MeasurementNoise``): the law sees q + n_q and
    q̇ + n_q̇; standard deviations per joint, (rad, m, m) and (rad/s, m/s, m/s)."""

    q_std: NonNegTriple = [0.0, 0.0, 0.0]
    qd_std: NonNegTriple = [0.0, 0.0, 0.0]


class BoundsSpec(Strict):
    """Divergence bounds (``simulate(bounds=...)``); omitted: the simulator's defaults."""

    q: Pos | None = None
    qd: Pos | None = None
    tau: Pos | None = None


class MetricsSpec(Strict):
    """How the metrics are taken: over ``window`` = [t0, t1] s, the score window (omitted: the
    whole run; a scenario should say why its window starts where it does), with the settling
    band ``band`` (fraction of the excursion) and absolute floor ``atol``. ``resolution`` is the
    per-joint floor (rad, m, m) below which two errors are "below resolution" in a comparison
    (omitted: :data:`cyltrack.stats.RESOLUTION`, an encoder's)."""

    window: Annotated[list[NonNeg], Field(min_length=2, max_length=2)] | None = None
    band: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.02
    atol: NonNeg = 0.0
    resolution: PosTriple | None = None


class TuningSpec(Strict):
    """The bounds ``cyltrack tune`` and ``cyltrack benchmark`` hold a gain set to by default
    (:class:`cyltrack.sweep.tuning.Constraints`; their options override them): the peak of the
    commanded torque under the plant's ``tau_max`` from ``peak_from`` s on, with
    ``actuator_limits`` (false: the scenario has no actuators, so no peak or chattering bound),
    and the plant's joint limits with ``joint_limits``. A scenario should say why."""

    peak_from: NonNeg = Field(default=0.0, description="s; the peak bound holds from here on")
    actuator_limits: bool = True
    joint_limits: bool = True


GainValue = float | list[float]


class ScenarioFile(Strict):
    """One scenario file. The id is the file's path under ``cyltrack/data/scenarios`` without
    ``.toml`` (``paper/constant@1.toml`` → ``paper/constant@1``): the version is in the name."""

    description: Annotated[str, Field(min_length=1)]
    reference: ReferenceSpec
    duration: Pos = Field(description="s; a whole multiple of dt_control")
    dt_control: Pos = Field(default=1e-3, description="control period, s (ZOH)")
    substeps: Annotated[int, Field(ge=1)] = Field(default=1, description="RK4 steps per period")
    q0: Triple | None = Field(default=None, description="omitted: the reference's start")
    qd0: Triple | None = Field(default=None, description="omitted: at rest")
    seed: Annotated[int, Field(ge=0)] = Field(default=0, description="disturbance/noise seed")
    plant: ArmSpec = Field(default_factory=ArmSpec, description="the true arm")
    model: ArmSpec = Field(default_factory=ArmSpec,
                           description="the controllers' nominal arm; starts from Table 1, not "
                                       "from [plant]: a plant change the model lacks is model "
                                       "uncertainty")
    disturbance: list[DisturbanceSpec] = Field(default_factory=list)
    noise: NoiseSpec | None = None
    within_limits: bool | None = Field(
        default=None, description="q0 and the reference must lie within the plant's joint "
                                  "limits [q_min, q_max] (bad input otherwise); omitted: true, "
                                  "except for the paper's scenarios as printed (paper/*)")
    saturation: Literal["arm"] | PosTriple | None = Field(
        default=None, description="'arm' (the plant's tau_max) or three limits; omitted: none")
    bounds: BoundsSpec | None = None
    metrics: MetricsSpec = Field(default_factory=MetricsSpec)
    tuning: TuningSpec = Field(default_factory=TuningSpec)
    controllers: Annotated[list[str], Field(min_length=1)] | None = Field(
        default=None, description="default controllers of this scenario (registry names)")
    gains: dict[str, dict[str, GainValue]] = Field(
        default_factory=dict, description="gain overrides per controller name")
    vary: dict[str, Any] | None = Field(
        default=None, description="passed through to cyltrack.sweep (tables, numbers, arrays "
                                  "of numbers, strings)")


def json_schema() -> dict[str, Any]:
    """The JSON schema of a scenario file (draft 2020-12, as pydantic writes it)."""
    schema = ScenarioFile.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "cyltrack scenario file"
    return schema
