"""``simulate``: one closed-loop rollout of a controller on the arm (docs: *Concepts*, "The
closed loop"): the law runs every ``dt_control`` with its output held (zero-order hold), the plant
is integrated by fixed-step RK4 with ``substeps`` steps per period."""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

import cyltrack
from cyltrack import validation as v
from cyltrack.control.abi import aligned_vector
from cyltrack.control.base import Controller
from cyltrack.control.sampled import check_before_run
from cyltrack.model.arm import CylindricalArm
from cyltrack.model.dynamics import gravity2_many, mass_diag_many
from cyltrack.sim import warmup
from cyltrack.sim.disturbance import (
    Disturbance,
    MeasurementNoise,
    check_disturbances,
    sample_disturbances,
)
from cyltrack.sim.engine import (
    LIM_CMD,
    LIM_CS,
    LIM_JHI,
    LIM_JLO,
    LIM_KS,
    LIM_QLO,
    LIM_TAU,
    NLIM,
    REASONS,
    compiled,
    rollout_one,
)
from cyltrack.sim.result import Divergence, DivergenceError, Result
from cyltrack.validation import FloatArray

#: the divergence bounds are derived from the run (:func:`divergence_bounds`): the time in which
#: a joint at its speed bound crosses its whole bounded range, s
CROSSING_TIME = 0.01
#: the bounds a user may set (``bounds=``): |q| (rad, m), |q̇| (rad/s, m/s), |τ| (N·m, N)
BOUND_KEYS = ("q", "qd", "tau")


def reference_range(Qd: FloatArray, Qdd: FloatArray) -> FloatArray:
    """The reference's part of the divergence bounds, (3, 3): its lowest and highest q_d and
    its largest |q̇_d| per joint, by rows. A run computes it once; a batch's plants share it."""
    # by contiguous rows: numpy reduces axis 0 of an (N, 3) array ten times slower (the
    # extrema are exact, so only a ±0 tie could differ, and the bounds built on it cannot)
    qd, qdd = np.ascontiguousarray(Qd.T), np.ascontiguousarray(Qdd.T)
    return np.stack([qd.min(axis=1), qd.max(axis=1), np.max(np.abs(qdd), axis=1)])


def divergence_bounds(plant: CylindricalArm, nominal: CylindricalArm, q0: FloatArray,
                      qd0: FloatArray, ref: FloatArray, tau_limit: FloatArray,
                      bounds: dict[str, float] | None = None) -> FloatArray:
    """The run's divergence bounds (12,): q_lo, q_hi, |q̇| max, |τ command| max per joint.

    The working range [lo, hi] of joint j is the hull of its joint limits, q0 and the
    reference; of width w, the bounds on q are [lo − w, hi + w] (an arm that is a whole range
    beyond where it may go has left the run, not overshot). The speed bound is the speed that
    crosses those bounds, 3w, in :data:`CROSSING_TIME` (and at least twice |q̇0| and the
    reference's largest speed); the command bound is the largest inertia of plant and model on
    the q3 bounds times that speed over :data:`CROSSING_TIME`, plus gravity (and at least ten
    times a finite saturation limit). For the physical arm on the physical sinusoid: q3 ∈
    [−0.3, 1.5] m, 180 m/s. ``bounds`` (keys :data:`BOUND_KEYS`) replaces one by a symmetric
    bound, |q| ≤ b, |q̇| ≤ b or |τ| ≤ b. ``ref`` is the run's :func:`reference_range`."""
    return divergence_bounds_many([plant], nominal, q0, qd0, ref,
                                  np.asarray(tau_limit, dtype=np.float64)[None], bounds)[0]


def divergence_bounds_many(plants: Sequence[CylindricalArm], nominal: CylindricalArm,
                           q0: FloatArray, qd0: FloatArray, ref: FloatArray,
                           tau_limits: FloatArray,
                           bounds: dict[str, float] | None = None) -> FloatArray:
    """:func:`divergence_bounds` of each plant of a batch, (N, 12), from each one's saturation
    limits ``tau_limits`` (N, 3): one pass of array operations over the plants, the same
    values as plant by plant."""
    if bounds is not None and not isinstance(bounds, Mapping):
        raise v.ArgumentTypeError(f"bounds: expected a dict of q, qd, tau bounds or None, got "
                                  f"{bounds!r}")
    N = len(plants)
    lo = np.minimum(np.minimum(np.array([p.params.q_min for p in plants]), q0), ref[0])
    hi = np.maximum(np.maximum(np.array([p.params.q_max for p in plants]), q0), ref[1])
    w = hi - lo
    q_lo, q_hi = lo - w, hi + w
    qd_max = np.maximum((q_hi - q_lo) / CROSSING_TIME,
                        2.0 * np.maximum(np.abs(qd0), ref[2]))
    # the inertia at the ends of q3's bounds (M11 is a quadratic in q3, M22 and M33 constants)
    P = np.stack([p.pack() for p in plants])
    Pn = np.ascontiguousarray(np.broadcast_to(nominal.pack(), P.shape))
    m = np.empty((4, N, 3))
    for r, (A, z) in enumerate(((P, q_lo), (P, q_hi), (Pn, q_lo), (Pn, q_hi))):
        mass_diag_many(A, np.ascontiguousarray(z[:, 2]), m[r])
    gravity = np.zeros((N, 3))  # |G(q)|: G_1 = G_3 = 0
    gravity2_many(P, gravity[:, 1])
    tau = m.max(axis=0) * qd_max / CROSSING_TIME + gravity
    finite = np.isfinite(tau_limits)
    tau[finite] = np.maximum(tau[finite], 10.0 * tau_limits[finite])
    if bounds is not None:
        unknown = sorted(set(bounds) - set(BOUND_KEYS))
        if unknown:
            raise ValueError(f"bounds: unknown key(s) {unknown}; known: {sorted(BOUND_KEYS)}")
        b = {k: v.positive(f"bounds[{k!r}]", x) for k, x in bounds.items()}
        if "q" in b:
            q_lo, q_hi = np.full((N, 3), -b["q"]), np.full((N, 3), b["q"])
        if "qd" in b:
            qd_max = np.full((N, 3), b["qd"])
        if "tau" in b:
            tau = np.full((N, 3), b["tau"])
    return np.concatenate([q_lo, q_hi, qd_max, tau], axis=1).astype(np.float64)


def limits_row(plant: CylindricalArm, tau_limit: FloatArray, bounds: FloatArray) -> FloatArray:
    """A rollout's row of the engine's ``limits`` (layout ``engine.LIM_*``): saturation,
    divergence bounds (:func:`divergence_bounds`), the plant's joint limits and end stops."""
    return limits_rows([plant], np.asarray(tau_limit)[None], np.asarray(bounds)[None])[0]


def limits_rows(plants: Sequence[CylindricalArm], tau_limits: FloatArray,
                bounds: FloatArray) -> FloatArray:
    """:func:`limits_row` of each plant of a batch, (N, NLIM), from (N, 3) saturation limits
    and (N, 12) divergence bounds."""
    rows = np.empty((len(plants), NLIM))
    rows[:, LIM_TAU:LIM_TAU + 3] = tau_limits
    rows[:, LIM_QLO:LIM_CMD + 3] = bounds
    for col, name in ((LIM_JLO, "q_min"), (LIM_JHI, "q_max"), (LIM_KS, "stop_stiffness"),
                      (LIM_CS, "stop_damping")):
        rows[:, col:col + 3] = [getattr(p.params, name) for p in plants]
    return rows


@dataclass(frozen=True)
class Prepared:
    """A validated run, sampled on the control grid: everything the kernel needs."""

    t: FloatArray
    Qd: FloatArray
    Qdd: FloatArray
    Qddd: FloatArray
    D: FloatArray
    Nq: FloatArray
    Nqd: FloatArray
    q0: FloatArray
    qd0: FloatArray
    #: the plant's row of the engine's ``limits`` (:func:`limits_row`)
    limits: FloatArray
    dt: float
    substeps: int
    delay: int
    config: dict[str, Any]
    #: the controller as it runs on this run (``Controller.for_run``); None: the one passed
    controller: Controller | None = None
    #: ``saturation`` and ``bounds`` as given, and the reference's :func:`reference_range`,
    #: for :meth:`limits_for` another plant
    saturation: Any = None
    bounds_spec: dict[str, float] | None = None
    ref_range: FloatArray | None = None

    @property
    def tau_limit(self) -> FloatArray:
        """The saturation limits (3,) (inf: none)."""
        return self.limits[LIM_TAU:LIM_TAU + 3]

    @property
    def bounds(self) -> FloatArray:
        """The divergence bounds (12,): q_lo, q_hi, |q̇| max, |τ| max per joint."""
        return self.limits[LIM_QLO:LIM_CMD + 3]

    def limits_for(self, plant: CylindricalArm, nominal: CylindricalArm) -> FloatArray:
        """The ``limits`` row of this run on another ``plant`` (a batch's): its own saturation
        (``"arm"``: its ``tau_max``), divergence bounds, joint limits and end stops."""
        return self.limits_for_many([plant], nominal)[0]

    def limits_for_many(self, plants: Sequence[CylindricalArm],
                        nominal: CylindricalArm) -> FloatArray:
        """:meth:`limits_for` each of ``plants``, (N, NLIM), in one pass."""
        tau_limits = np.stack([_saturation(self.saturation, p) for p in plants])
        ref = self.ref_range if self.ref_range is not None else reference_range(self.Qd,
                                                                                 self.Qdd)
        return limits_rows(plants, tau_limits, divergence_bounds_many(
            plants, nominal, self.q0, self.qd0, ref, tau_limits, self.bounds_spec))


def _builtin(cls: type) -> bool:
    from cyltrack.control import is_builtin

    return is_builtin(cls)


def _grid(duration: float, dt: float) -> int:
    return v.periods(duration, dt)


#: doubles a single rollout keeps per sample: t, q_d, q̇_d, q̈_d, d (13) and q, q̇, τ, τ_cmd (12);
#: the law's diagnostics and the measurement noise (6) come on top
DOUBLES_PER_SAMPLE = 25


def multisine_terms(reference: Any, disturbance: Any, n1: int) -> tuple[int, int]:
    """(sinusoid evaluations, peak bytes) of sampling ``reference`` and ``disturbance`` on
    ``n1`` samples: an uncertain reference evaluates 3·H sinusoids (and their two derivatives)
    one harmonic at a time; a band-limited noise n sinusoids at once, an (n1, n) array."""
    terms = 9 * int(getattr(reference, "n_harmonics", 0)) * n1
    peak = 0
    items = ([] if disturbance is None else [disturbance] if not isinstance(disturbance, Sequence)
             else list(disturbance))
    for d in items:
        n = int(getattr(d, "n", 0)) if type(d).__name__ == "BandLimitedNoise" else 0
        terms += n * n1
        peak = max(peak, 2 * 8 * n * n1)  # the phase matrix and its sine
    return terms, peak


def check_size(n1: int, substeps: int, *, diag: int = 0, noise: bool = False,
               reference: Any = None, disturbance: Any = None, runs: int = 1,
               profiles: int = 1) -> None:
    """Raise ``ValueError`` naming the limit (:data:`cyltrack.validation.LIMITS`) a run of
    ``n1`` samples would exceed, before anything is allocated: RK4 steps, sinusoid evaluations,
    and memory (``runs`` saved trajectories, ``profiles`` sampled disturbance profiles)."""
    v.within("integration", "periods × substeps", (n1 - 1) * substeps)
    terms, peak = multisine_terms(reference, disturbance, n1)
    v.within("terms", "sinusoid evaluations of the reference and disturbances", terms)
    per = DOUBLES_PER_SAMPLE + (6 if noise else 0) + max(runs, 1) * (12 + diag) \
        + 3 * max(profiles - 1, 0)
    v.within("memory", "bytes the run needs", 8 * n1 * per + peak)


def _reference(reference: Any, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    if not hasattr(reference, "sample"):
        raise v.ArgumentTypeError(f"reference: expected a cyltrack.reference object with "
                                  f".sample(t), got {type(reference).__name__}")
    with np.errstate(all="ignore"):  # an overflow is reported below, with its time
        out = reference.sample(t)
    if not (isinstance(out, tuple) and len(out) == 3):
        raise ValueError("reference: sample(t) must return (q_d, qd_d, qdd_d)")
    arrs = []
    for name, a in zip(("q_d", "qd_d", "qdd_d"), out, strict=True):
        arr = np.asarray(a, dtype=np.float64)
        if arr.shape != (t.shape[0], 3):
            raise ValueError(f"reference: {name} must have shape ({t.shape[0]}, 3) on the "
                             f"control grid, got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            k = int(np.argwhere(~np.isfinite(arr))[0, 0])
            raise ValueError(f"reference: {name} is not finite at t = {t[k]:.6g} s (NaN or "
                             f"±inf: check its parameters, e.g. a frequency too high for float64)")
        arrs.append(np.require(arr, np.float64, ["C", "W"]))  # copies only if it must
    return arrs[0], arrs[1], arrs[2]


def _saturation(saturation: Any, plant: CylindricalArm) -> FloatArray:
    if saturation is None or saturation is False:
        return np.full(3, np.inf)
    if isinstance(saturation, str):
        if saturation != "arm":
            raise ValueError(f"saturation: must be None, 'arm' or 3 limits, got {saturation!r}")
        return np.asarray(plant.params.tau_max, dtype=np.float64)
    return np.asarray(v.triple("saturation", saturation, lower=0.0, strict=True))


def prepare(plant: CylindricalArm, controller: Controller | None, reference: Any,
            duration: float, *,
            q0: ArrayLike | None = None, qd0: ArrayLike | None = None, dt_control: float = 1e-3,
            substeps: int = 1, nominal: CylindricalArm | None = None,
            disturbance: Disturbance | Sequence[Disturbance] | None = None,
            noise: MeasurementNoise | None = None, saturation: Any = None,
            delay_steps: int = 0, seed: int | None = None,
            bounds: dict[str, float] | None = None,
            disturbance_scale: ArrayLike | None = None) -> Prepared:
    """Validate a run and sample its inputs on the control grid (no integration).

    ``controller`` None: a loop closed outside cyltrack's laws (a policy, :mod:`cyltrack.gym`),
    recorded as such in the config."""
    if not isinstance(plant, CylindricalArm):
        raise v.ArgumentTypeError(f"plant: expected CylindricalArm, got {type(plant).__name__}")
    if nominal is not None and not isinstance(nominal, CylindricalArm):
        raise v.ArgumentTypeError(f"nominal: expected CylindricalArm or None, got "
                                  f"{type(nominal).__name__}")
    if controller is not None and not isinstance(controller, Controller):
        raise v.ArgumentTypeError(f"controller: expected a cyltrack.control controller, got "
                                  f"{type(controller).__name__}")
    v.positive("dt_control", dt_control)
    if controller is not None and not _builtin(type(controller)):
        from cyltrack.control.probe import probe

        probe(controller, (nominal or plant).params, float(dt_control))
    substeps = v.integer("substeps", substeps, minimum=1, limit="substeps")
    delay_steps = v.integer("delay_steps", delay_steps, minimum=0)
    seed = v.seed("seed", seed)
    if noise is not None and not isinstance(noise, MeasurementNoise):
        raise v.ArgumentTypeError(f"noise: expected MeasurementNoise or None, got "
                                  f"{type(noise).__name__}")
    check_disturbances(disturbance)
    n = _grid(duration, dt_control)
    if delay_steps > n:  # the engine keeps delay + 1 commands: a delay past the run is none
        raise ValueError(f"delay_steps: must be <= the run's {n} periods, got {delay_steps}")
    duration, dt_control = float(duration), float(dt_control)
    check_size(n + 1, substeps, diag=0 if controller is None else len(controller.diag_names),
               noise=noise is not None, reference=reference, disturbance=disturbance)
    t: FloatArray = np.arange(n + 1, dtype=np.float64) * float(dt_control)
    Qd, Qdd, Qddd = _reference(reference, t)
    x0 = Qd[0].copy() if q0 is None else v.vector("q0", q0)
    v0 = np.zeros(3) if qd0 is None else v.vector("qd0", qd0)
    ss = np.random.SeedSequence(seed)
    rng_d, rng_n = (np.random.default_rng(s) for s in ss.spawn(2))
    D = np.ascontiguousarray(sample_disturbances(disturbance, t, rng_d))
    if disturbance_scale is not None:
        D = D * v.vector("disturbance_scale", disturbance_scale)
    if noise is None:
        Nq = Nqd = np.zeros((0, 3))
    else:
        Nq, Nqd = noise.sample(n + 1, rng_n)
    nominal = nominal if nominal is not None else plant
    # what the law takes from the run (ASMC-NN's input scales and centres), before the config
    # records it; a batch prepares once, so its rollouts share it
    if controller is not None:
        controller = controller.for_run(t, Qd, Qdd, nominal)
    tau_limit = _saturation(saturation, plant)
    ref = reference_range(Qd, Qdd)
    bnd = divergence_bounds(plant, nominal, x0, v0, ref, tau_limit, bounds)
    dist_list = ([] if disturbance is None else
                 [disturbance] if not isinstance(disturbance, Sequence) else list(disturbance))
    config: dict[str, Any] = {
        "cyltrack_version": cyltrack.__version__,
        "controller": None if controller is None else controller.describe(),
        "reference": reference.describe() if hasattr(reference, "describe") else repr(reference),
        "plant": repr(plant.params), "model": repr(nominal.params),
        "model_is_plant": nominal == plant,
        "duration": float(duration), "dt_control": float(dt_control), "substeps": int(substeps),
        "integrator": "RK4 (fixed step), zero-order hold on the control",
        "q0": x0.tolist(), "qd0": v0.tolist(),
        "disturbance": [d.describe() for d in dist_list],
        "noise": None if noise is None else noise.describe(),
        "saturation": None if not np.all(np.isfinite(tau_limit)) else tau_limit.tolist(),
        "delay_steps": int(delay_steps), "seed": seed,
        "disturbance_scale": (None if disturbance_scale is None
                              else np.asarray(disturbance_scale, dtype=float).tolist()),
        "bounds": {"q_lo": bnd[0:3].tolist(), "q_hi": bnd[3:6].tolist(),
                   "qd": bnd[6:9].tolist(), "tau": bnd[9:12].tolist()},
        "joint_limits": {"q_min": list(plant.params.q_min), "q_max": list(plant.params.q_max)},
        "end_stops": None if not plant.params.has_end_stops else {
            "stiffness": list(plant.params.stop_stiffness),
            "damping": list(plant.params.stop_damping)},
        # the law's discrete-time stability numbers at this period (warns when over the bound)
        "sampled_data": [] if controller is None else check_before_run(
            controller, nominal.params, float(dt_control), plant.params),
    }
    return Prepared(t=t, Qd=Qd, Qdd=Qdd, Qddd=Qddd, D=D, Nq=Nq, Nqd=Nqd, q0=x0, qd0=v0,
                    limits=limits_row(plant, tau_limit, bnd), dt=float(dt_control),
                    substeps=int(substeps), delay=int(delay_steps), config=config,
                    controller=controller, saturation=saturation, bounds_spec=bounds,
                    ref_range=ref)


def simulate(plant: CylindricalArm, controller: Controller, reference: Any, duration: float, *,
             q0: ArrayLike | None = None, qd0: ArrayLike | None = None,
             dt_control: float = 1e-3, substeps: int = 1, nominal: CylindricalArm | None = None,
             model: CylindricalArm | None = None,
             disturbance: Disturbance | Sequence[Disturbance] | None = None,
             noise: MeasurementNoise | None = None, saturation: Any = None,
             delay_steps: int = 0, on_divergence: str = "stop", seed: int | None = None,
             bounds: dict[str, float] | None = None,
             disturbance_scale: ArrayLike | None = None) -> Result:
    """Run ``controller`` on ``plant`` tracking ``reference`` for ``duration`` seconds.

    ``nominal`` is the controller's nominal arm, the model it is given (default: the plant
    itself, an exact model); the law never sees the plant. ``model=`` is its deprecated name.
    The initial state defaults to the reference's start, at rest. ``saturation`` is None
    (none), ``"arm"`` (the plant's ``tau_max``) or three limits. ``disturbance_scale`` multiplies
    the sampled disturbance per joint (what a batch varies). ``seed`` seeds the disturbance
    and noise generators (``SeedSequence(seed).spawn(2)``). ``on_divergence="stop"`` returns a
    flagged, truncated result; ``"raise"`` raises :class:`DivergenceError`.
    """
    if model is not None:
        if nominal is not None:
            raise ValueError("nominal: give nominal= or its deprecated name model=, not both")
        warnings.warn("simulate(model=...) is deprecated: use nominal=", DeprecationWarning,
                      stacklevel=2)
        nominal = model
    if not isinstance(on_divergence, str) or on_divergence not in ("stop", "raise"):
        raise ValueError(f"on_divergence: must be 'stop' or 'raise', got {on_divergence!r}")
    prep = prepare(plant, controller, reference, duration, q0=q0, qd0=qd0,
                   dt_control=dt_control, substeps=substeps, nominal=nominal,
                   disturbance=disturbance, noise=noise, saturation=saturation,
                   delay_steps=delay_steps, seed=seed, bounds=bounds,
                   disturbance_scale=disturbance_scale)
    return run_prepared(plant, controller, nominal if nominal is not None else plant, prep,
                        on_divergence=on_divergence)


def aligned_state(cols: int) -> FloatArray:
    """A (1, cols) float64 array starting on a cache line
    (:func:`~cyltrack.control.abi.aligned_vector`), as :func:`~cyltrack.sim.engine.aligned_rows`
    makes a batch's (which is compiled for the batch's literal lane count: calling it from here
    compiled a second copy)."""
    return aligned_vector(cols).reshape((1, cols))


def run_prepared(plant: CylindricalArm, controller: Controller, nominal: CylindricalArm,
                 prep: Prepared, *, on_divergence: str = "stop") -> Result:
    """Run a prepared run: ``prep.controller`` (what ``prepare`` made of ``controller`` for
    this run), or ``controller`` where ``prep`` carries none."""
    if prep.controller is not None:
        controller = prep.controller
    n1 = prep.t.shape[0]
    nd = len(controller.diag_names)
    # the engine with one lane, saving the trajectory; every row up to the last recorded one is
    # written by it, the rest is cut off
    rec = [np.empty((1, n1, 3)) for _ in range(4)]
    rec_diag = np.empty((1, n1, nd))
    status = np.zeros((1, 4), dtype=np.int64)
    events = np.zeros((1, 3, 3))
    # one lane: the law's state is (1, n_s), on a cache line as in a batch
    state0 = np.asarray(controller.initial_state(nominal.params, prep.dt), dtype=np.float64)
    state = aligned_state(state0.shape[0])
    state[0] = state0
    noise = (prep.Nq[None], prep.Nqd[None]) if prep.Nq.shape[0] else (np.zeros((0, n1, 3)),) * 2
    # the engine, then the law: each compiled here, or by a warm-up process that holds it
    warmup.wait("one")
    engine = compiled(rollout_one)
    warmup.wait(warmup.law_item(controller.name))
    engine(
        controller.law, plant.pack()[None].copy(), 0, 1, nominal.pack().copy(),
        controller.law_gains(), state, prep.dt, prep.substeps, (prep.Qd, prep.Qdd, prep.Qddd),
        prep.D[None], np.ones((1, 3)), noise, prep.limits[None].copy(), prep.delay, prep.q0,
        prep.qd0, nd, 0, np.zeros((0, 9, 3)), status, events, tuple(rec), rec_diag)
    rows = int(status[0, 0])
    divergence = None
    if status[0, 1]:
        divergence = Divergence(time=float(prep.t[min(rows, n1 - 1)]), joint=int(status[0, 2]),
                                reason=REASONS[int(status[0, 3])])
        if on_divergence == "raise":
            raise DivergenceError(divergence)
    s = slice(0, rows)
    q, qd, tau, cmd = (o[0, s] for o in rec)
    delta_inputs = None
    if controller.delta_form is not None:
        delta_inputs = (plant.pack(), nominal.pack(),
                        np.asarray(controller.gains.lam, dtype=np.float64),  # type: ignore[attr-defined]
                        controller.delta_form == "printed")
    return Result(t=prep.t[s], q=q, qd=qd, q_d=prep.Qd[s], qd_d=prep.Qdd[s], qdd_d=prep.Qddd[s],
                  tau=tau, tau_cmd=cmd, d=prep.D[s],
                  diag={name: rec_diag[0, s, i] for i, name in enumerate(controller.diag_names)},
                  divergence=divergence, config=prep.config, delta_inputs=delta_inputs,
                  limit_sums=events[0])
