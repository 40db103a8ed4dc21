"""A step runtime: one of cyltrack's compiled laws, called one control period at a time, for a
real arm's loop.

    rt = Runtime(cyltrack.control.make("smc"), dt=1e-3, tau_limit="arm")
    rt.reset()
    every period:  tau = rt.step(t, q, qd, q_d, qd_d, qdd_d)    # measured state in, torque out

The law is the very function :func:`cyltrack.simulate` runs (one lane, :mod:`cyltrack.control.abi`),
with its memory (integrals, filters, network weights) in the runtime's state: stepping a run's
recorded states and reference through :meth:`Runtime.step` gives the run's commanded torques
bit for bit (``tests/test_runtime.py``, every law). Nothing is allocated per call: the inputs are
copied into preallocated (3, 1) buffers and the torque is returned in one preallocated (3,) array,
overwritten by the next call (copy it to keep it).

The ros2_control shape (a controller's ``update(time, period)`` reading its state and reference
interfaces and writing its command interfaces; ros2_control's ``controller_interface``
documentation) is :meth:`Runtime.update`: write the measured state into
``state_interfaces["q"]``/``["qd"]`` and the reference into ``reference_interfaces``, call
``update(time, period)``, read ``command_interfaces["tau"]``. A period that differs from the
law's ``dt`` by more than :data:`PERIOD_TOLERANCE` gives one :class:`PeriodWarning` (laws with
memory integrate at ``dt``: a different period changes what they compute) and is counted.

Latency: every call's duration (``time.perf_counter_ns``) goes into a ring of the last
``history`` calls; :meth:`Runtime.latency` gives p50, p99 and max (µs) and the overruns, calls
that took longer than the period. Snapshots (:meth:`Runtime.snapshot`, :meth:`Runtime.restore`)
copy the law's memory and the time, for logging and for a bumpless restart (a controller
restarted from a snapshot continues exactly where it stopped).

What a C++ ros2_control plugin would need: the law compiled ahead of time to a C symbol of the
ABI's signature (numba's ``cfunc`` of ``LAW_SIGNATURE`` gives an address a C++
``ControllerInterface::update`` can call with pointers to its state, reference and command
buffers, the law's gains vector (``Controller.law_gains()``: the packed gains, then the
controller's constants, such as ASMC-NN's centres) and model, and the law's state array), the
Python interpreter embedded in the controller's process to compile or load it, and the gains
vector and state allocated by the plugin. This module is the Python side of that contract;
``examples/udp_bridge.py`` runs it over UDP against a simulated arm.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from cyltrack import validation as v
from cyltrack.control.base import Controller
from cyltrack.model.arm import CylindricalArm
from cyltrack.validation import FloatArray

#: a period further than this (relative) from the law's dt gives a PeriodWarning
PERIOD_TOLERANCE = 0.01


class PeriodWarning(RuntimeWarning):
    """``update`` was called with a period other than the law's dt."""


@dataclass(frozen=True)
class Snapshot:
    """The law's memory (a copy) and the runtime's time and step count when it was taken, with
    the gains vector it ran with (``law_gains()``: a neural law's weights only mean something
    with the centres they were learned on)."""

    controller: str
    t: float
    steps: int
    state: FloatArray
    gains: FloatArray


@dataclass(frozen=True)
class Latency:
    """Per-call durations of the last calls, µs."""

    calls: int
    p50: float
    p99: float
    max: float
    overruns: int  # calls that took longer than the period
    period_mismatches: int  # update() calls whose period differed from dt


class Runtime:
    """A controller stepped one period at a time (see the module docstring).

    ``nominal`` is the controller's nominal arm (default ``CylindricalArm()``); ``dt`` the law's
    control period, s; ``reference`` and ``duration``, where given, the run the law will track,
    so that it takes from it what it takes in ``simulate`` (``Controller.for_run``: ASMC-NN's
    input scales and centres); without them it runs with its gains as they are; ``tau_limit``
    None (no clipping), ``"arm"`` (the nominal arm's ``tau_max``) or three limits, applied to
    the returned torque as the simulator's saturation is; ``history`` the number of calls the
    latency statistics keep.
    """

    def __init__(self, controller: Controller, *, nominal: CylindricalArm | None = None,
                 dt: float = 1e-3, tau_limit: Any = None, history: int = 100_000,
                 reference: Any = None, duration: float | None = None) -> None:
        from cyltrack.sim.engine import aligned_rows

        if not isinstance(controller, Controller):
            raise ValueError(f"controller: expected a cyltrack.control controller, got "
                             f"{type(controller).__name__}")
        nominal = CylindricalArm() if nominal is None else nominal
        if not isinstance(nominal, CylindricalArm):
            raise ValueError(f"nominal: expected CylindricalArm or None, got "
                             f"{type(nominal).__name__}")
        if isinstance(history, bool) or not isinstance(history, int) or history < 1:
            raise ValueError(f"history: must be an integer >= 1, got {history!r}")
        self.dt = v.positive("dt", dt)
        if reference is not None:
            # what the law takes from the run it will track (ASMC-NN's input scales and
            # centres, Controller.for_run), from the reference on the run's grid, as simulate
            if duration is None:
                raise ValueError("duration: needed with reference= (the run's length, s)")
            n = round(v.positive("duration", duration) / self.dt)
            t = np.arange(n + 1, dtype=np.float64) * self.dt
            q_d, qd_d, _ = reference.sample(t)
            controller = controller.for_run(t, np.asarray(q_d), np.asarray(qd_d), nominal)
        self.controller = controller
        self.nominal = nominal
        if tau_limit is None:
            self.tau_limit = np.full(3, np.inf)
        elif isinstance(tau_limit, str):
            if tau_limit != "arm":
                raise ValueError(f"tau_limit: must be None, 'arm' or 3 limits, got "
                                 f"{tau_limit!r}")
            self.tau_limit = np.asarray(nominal.params.tau_max, dtype=np.float64)
        else:
            self.tau_limit = np.asarray(v.triple("tau_limit", tau_limit, lower=0.0,
                                                 strict=True))
        self._neg_limit = -self.tau_limit
        self._law = controller.law  # compiled (or loaded from the cache) here, not in step()
        self._gains = controller.law_gains()
        self._model = nominal.pack().copy()
        self._state0 = np.asarray(controller.initial_state(nominal.params, self.dt),
                                  dtype=np.float64)
        self._state = aligned_rows(1, self._state0.shape[0])
        self._q = np.zeros((3, 1))
        self._qd = np.zeros((3, 1))
        self._rd = np.zeros(3)
        self._rdd = np.zeros(3)
        self._rddd = np.zeros(3)
        self._cmd = np.zeros((3, 1))
        self.diag_names = controller.diag_names
        self._diag = np.zeros((len(self.diag_names), 1))
        self._tau = np.zeros(3)
        self._lat = np.zeros(history, dtype=np.int64)
        #: what update() reads and writes (ros2_control's interfaces), preallocated
        self.state_interfaces = {"q": np.zeros(3), "qd": np.zeros(3)}
        self.reference_interfaces = {"q_d": np.zeros(3), "qd_d": np.zeros(3),
                                     "qdd_d": np.zeros(3)}
        self.command_interfaces = {"tau": np.zeros(3)}
        self.reset()

    def reset(self) -> None:
        """Back to the law's initial memory, t = 0, statistics cleared."""
        self._state[0] = self._state0
        self._cmd[:] = 0.0
        self._diag[:] = 0.0
        self._tau[:] = 0.0
        self.t = 0.0
        self.steps = 0
        self._calls = 0
        self._overruns = 0
        self._mismatch = 0
        self._warned = False

    def step(self, t: float, q: ArrayLike, qd: ArrayLike, q_d: ArrayLike, qd_d: ArrayLike,
             qdd_d: ArrayLike) -> FloatArray:
        """The torque for measured (q, q̇) at time t and the reference (q_d, q̇_d, q̈_d) there:
        a (3,) array owned by the runtime, overwritten by the next call."""
        t0 = time.perf_counter_ns()
        self._q[:, 0] = q
        self._qd[:, 0] = qd
        self._rd[:] = q_d
        self._rdd[:] = qd_d
        self._rddd[:] = qdd_d
        self._law(float(t), self.dt, self._q, self._qd, self._rd, self._rdd, self._rddd,
                  self._gains, self._model, self._state, self._cmd, self._diag)
        np.clip(self._cmd[:, 0], self._neg_limit, self.tau_limit, out=self._tau)
        self.t = float(t)
        self.steps += 1
        el = time.perf_counter_ns() - t0
        self._lat[self._calls % self._lat.shape[0]] = el
        self._calls += 1
        if el > self.dt * 1e9:
            self._overruns += 1
        return self._tau

    @property
    def tau_cmd(self) -> FloatArray:
        """The law's last commanded torque before clipping, (3,) (a view)."""
        return self._cmd[:, 0]

    @property
    def diag(self) -> dict[str, float]:
        """The law's last diag values by name."""
        return {name: float(self._diag[i, 0]) for i, name in enumerate(self.diag_names)}

    def update(self, time: float, period: float) -> None:
        """ros2_control's shape: read ``state_interfaces`` and ``reference_interfaces``, write
        ``command_interfaces["tau"]``. ``period`` is the time since the last update, s."""
        if abs(period - self.dt) > PERIOD_TOLERANCE * self.dt:
            self._mismatch += 1
            if not self._warned:
                self._warned = True
                warnings.warn(f"update: period {period:.6g} s differs from the law's dt "
                              f"{self.dt:.6g} s by more than {PERIOD_TOLERANCE:.0%}: the law "
                              f"integrates its memory at dt (counted in latency())",
                              PeriodWarning, stacklevel=2)
        si, ri = self.state_interfaces, self.reference_interfaces
        tau = self.step(time, si["q"], si["qd"], ri["q_d"], ri["qd_d"], ri["qdd_d"])
        self.command_interfaces["tau"][:] = tau

    def latency(self) -> Latency:
        """Statistics of the calls kept (the last ``history``)."""
        k = min(self._calls, self._lat.shape[0])
        if k == 0:
            return Latency(0, float("nan"), float("nan"), float("nan"), 0, self._mismatch)
        us = self._lat[:k] / 1e3
        return Latency(self._calls, float(np.percentile(us, 50)), float(np.percentile(us, 99)),
                       float(us.max()), self._overruns, self._mismatch)

    def snapshot(self) -> Snapshot:
        """A copy of the law's memory with the time and step count."""
        return Snapshot(self.controller.name, self.t, self.steps, self._state[0].copy(),
                        self._gains.copy())

    def restore(self, snap: Snapshot) -> None:
        """Continue from ``snap`` (taken from a runtime of the same law, gains and constants:
        for ASMC-NN the same network, so the same ``reference`` placing its centres)."""
        if not isinstance(snap, Snapshot):
            raise ValueError(f"snap: expected a Snapshot, got {type(snap).__name__}")
        if snap.controller != self.controller.name or snap.state.shape != self._state0.shape:
            raise ValueError(f"snap: taken from {snap.controller!r} with state of shape "
                             f"{snap.state.shape}, this runtime runs "
                             f"{self.controller.name!r} with {self._state0.shape}")
        n_g = self.controller.gains.packed_size()
        for part, what in ((slice(0, n_g), "its gains"),
                           (slice(n_g, None), "its constants (a network's centres: another "
                                              "reference?)")):
            if not np.array_equal(snap.gains[part], self._gains[part], equal_nan=True):
                raise ValueError(f"snap: taken with other gains or constants than this "
                                 f"runtime's {self.controller.name!r}: {what} differ; restore "
                                 f"into a runtime built with the same gains and reference")
        self._state[0] = snap.state
        self.t = snap.t
        self.steps = snap.steps
