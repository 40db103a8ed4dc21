"""The probe a law that is not cyltrack's own passes before its first run.

A law runs compiled inside the simulator's loop, where an index past an array's end is not
checked (it reads or overwrites other memory) and a typing error surfaces as numba's message
about the loop, not about the law. So, once per controller class and process, before the first
run, :func:`probe`:

1. checks that ``law`` was made by :func:`cyltrack.control.abi.compile_law`;
2. compiles it to the law signature (:data:`cyltrack.control.abi.LAW_SIGNATURE`), turning a
   typing error into one that names the law;
3. checks ``initial_state`` returns a 1-D float array;
4. calls a bounds-checked compilation of the same Python function (numba's
   ``boundscheck=True``) on two lanes with arrays of exactly the declared sizes: ``diag`` with
   ``len(diag_names)`` rows and ``state`` with ``initial_state``'s length. An index beyond them
   is an error naming which array and what the class declares;
5. checks every torque it wrote is finite (a torque left unwritten is NaN here).

Each failure is a :class:`LawError` (a ``ValueError``) saying what to fix.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cyltrack.control.base import Controller
from cyltrack.model.params import ArmParameters

_PASSED: set[tuple[type, int, int]] = set()


class LawError(ValueError):
    """A user's law fails the probe; the message says what to fix."""


def _raw_law(cls: type[Controller]) -> Any:
    for klass in cls.__mro__:
        if "law" in klass.__dict__:
            law = klass.__dict__["law"]
            return getattr(law, "law", law)  # the _CompiledLaw descriptor holds the function
    return None


def probe(controller: Controller, nominal: ArmParameters | None = None, dt: float = 1e-3
          ) -> None:
    """Check ``controller``'s law (module docstring); returns quietly when it passes."""
    from numba.core.dispatcher import Dispatcher
    from numba.core.errors import NumbaError

    from cyltrack.control.abi import abi_compiled
    from cyltrack.sim.engine import aligned_rows

    cls = type(controller)
    nominal = ArmParameters() if nominal is None else nominal
    where = f"{cls.__module__}.{cls.__qualname__}"
    raw = _raw_law(cls)
    if not isinstance(raw, Dispatcher):
        raise LawError(f"{where}.law: not a compiled law; decorate the function with "
                       f"@cyltrack.control.abi.compile_law (got {type(raw).__name__})")
    try:
        abi_compiled(raw)
    except NumbaError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise LawError(f"{where}.law: does not compile to the law signature law(t, dt, q, qd, "
                       f"q_d, qd_d, qdd_d, gains, model, state, tau_out, diag) (q, qd, state, "
                       f"tau_out, diag 2-D float64, the rest 1-D): {first}") from None
    state0 = controller.initial_state(nominal, dt)
    if not (isinstance(state0, np.ndarray) and state0.ndim == 1
            and state0.dtype == np.float64):
        raise LawError(f"{where}.initial_state: must return a 1-D float64 array (its length "
                       f"is the state a law may use per lane), got {state0!r:.80}")
    nd, ns = len(controller.diag_names), int(state0.shape[0])
    key = (cls, nd, ns)
    if key in _PASSED:
        return
    from numba import njit

    checked = njit(boundscheck=True, error_model="numpy")(raw.py_func)
    L = 2
    q = np.ascontiguousarray(np.tile(np.array([[0.1], [0.4], [0.6]]), (1, L)))
    q[:, 1] += (0.05, 0.02, 0.03)
    qd = np.zeros((3, L))
    state = aligned_rows(L, ns)
    state[:] = state0
    tau = np.full((3, L), np.nan)
    diag = np.zeros((nd, L))
    ref = (np.array([0.15, 0.42, 0.62]), np.array([0.1, 0.05, 0.05]), np.zeros(3))
    try:
        checked(0.0, dt, q, qd, *ref, controller.law_gains(), nominal.pack().copy(), state,
                tau, diag)
    except IndexError as exc:
        raise LawError(f"{where}.law: indexes beyond its arrays ({exc}): diag has "
                       f"len(diag_names) = {nd} rows, state has initial_state's length "
                       f"{ns} per lane, q, qd and tau_out 3 rows, one column per lane; declare "
                       f"every diag row in diag_names and return the state the law uses from "
                       f"initial_state") from None
    if not np.all(np.isfinite(tau)):
        raise LawError(f"{where}.law: tau_out is not finite for a state at rest near the "
                       f"reference (got {tau[:, 0].tolist()}); write tau_out[j, lane] for every "
                       f"joint j and lane")
    _PASSED.add(key)
