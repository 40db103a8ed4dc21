"""The one calling convention every control law is compiled to (docs: *Concepts*, "The ABI").

    law(t, dt, q, qd, q_d, qd_d, qdd_d, gains, model, state, tau_out, diag) -> None

A law computes L closed loops at once, *lanes*: L rollouts that share the reference, the gains and
the nominal model and differ in their measured state and their memory. A single rollout is one
lane (L = 1); a batch calls the law once per control period for a whole group of lanes, so the
call, the checks and the copies around it are paid once per group, and a loop over lanes with a
branch-free body vectorises (lane l is column l of q, q̇, τ and diag, unit stride across lanes).
Lanes never interact: lane l's outputs depend on column l, row l of ``state`` and the shared
arguments alone, so a rollout gives the same numbers bit for bit in any lane of any group.

========  ==========  ============================================================================
argument  shape       meaning
========  ==========  ============================================================================
t         scalar      time of this control period's sample, s
dt        scalar      control period, s (laws that integrate their state use it)
q, qd     (3, L)      measured joint positions and velocities [θ1 rad, q2 m, q3 m] and rates,
                      lane l in column l
q_d …     (3,)        desired position, velocity, acceleration at t (shared by the lanes)
gains     (n_g,)      the law's gains, packed by its frozen gains dataclass (``Gains.pack()``;
                      a law reads them at offsets derived from the fields, ``Gains.offsets``),
                      then, from the next cache line, the constants its controller derives,
                      shared by the lanes
                      (``Controller.constants()``: ASMC-NN's centres, FSMC's rule base); the
                      whole vector is ``Controller.law_gains()``
model     (14,)       the controller's *nominal* arm, ``ArmParameters.pack()`` (never the plant)
state     (L, n_s)    memory the law owns and updates in place (integrals, filters, NN weights),
                      lane l in row l
tau_out   (3, L)      written by the law: the commanded torque [N·m, N, N], lane l in column l
diag      (n_d, L)    written by the law: what it reports (s, τ_NN, ‖W‖ …), stored per period
========  ==========  ============================================================================

All arrays are C-contiguous float64. A law is a plain Python function made a law with
:func:`compile_law`; the simulator receives it as a first-class function value of this one
signature, so the simulation loop is compiled once (and cached on disk) for every law, including a
user's own. A law is compiled (or loaded from the disk cache) the first time it is needed, not
when its module is imported: :func:`abi_compiled`, which ``Controller.law`` goes through. With
``NUMBA_DISABLE_JIT=1`` the same functions run as plain Python.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit, types
from numba.core.compiler_lock import global_compiler_lock
from numba.core.cpu import CPUTargetOptions
from numba.core.dispatcher import Dispatcher
from numba.extending import overload
from numba.np.unsafe.ndarray import to_fixed_tuple

_VEC = types.float64[::1]
_LANES = types.float64[:, ::1]

LAW_SIGNATURE = types.void(
    types.float64, types.float64,          # t, dt
    _LANES, _LANES,                        # q, qd
    _VEC, _VEC, _VEC,                      # q_d, qd_d, qdd_d
    _VEC, _VEC, _LANES,                    # gains, model, state
    _LANES, _LANES,                        # tau_out, diag
)
LAW_TYPE = types.FunctionType(LAW_SIGNATURE)


#: njit options for a helper a law calls per lane (not inlined) that allocates nothing and keeps
#: no array past the call: compiled without numba's reference counting (its ``_nrt`` option,
#: where this numba has it). Otherwise every call increments and decrements each array argument's
#: count, atomic operations; on an array a batch's threads share (a law's gains, and a slice of
#: them such as FSMC's rule base) the counter's cache line moves between the cores at each one.
NO_REFCOUNT: dict[str, Any] = {"_nrt": False} if hasattr(CPUTargetOptions, "_nrt") else {}


def compile_law(fn: Callable[..., None]) -> Any:
    """Make ``fn`` a law, compiled to the law signature on first use (:func:`abi_compiled`) and
    cached on disk. Use as a decorator.

    Division follows IEEE 754 (numba's ``error_model="numpy"``): x/0 is ±inf or NaN rather than
    a ZeroDivisionError, so a law's loop over lanes carries no exception branch per division (it
    would keep the loop from vectorising), and a non-finite command is what the simulator flags
    as divergence.

    Not compiled here: compiling, or loading from the disk cache, every law when the control
    package is imported took about a second of ``import cyltrack``, for laws a run mostly does
    not use.
    """
    return njit(cache=True, error_model="numpy")(fn)


def compiled_to(dispatcher: Any, signature: Any) -> Any:
    """``dispatcher`` with ``signature`` compiled, from the disk cache when it is there, and
    compilation then disabled: the state ``njit(signature)`` leaves a dispatcher in, so that a
    first-class function passed to it is converted to the signature, never compiled anew, and
    other argument types raise ``TypeError``. For dispatchers made without a signature, which
    compile nothing at import (the laws, the simulation engine). Plain Python functions
    (``NUMBA_DISABLE_JIT=1``) are returned as they are.
    """
    args = tuple(signature.args)
    if isinstance(dispatcher, Dispatcher) and args not in dispatcher.overloads:
        # numba's own lock (reentrant, held by compile too): two threads asking for one
        # function compile it once, and neither sees it half done
        with global_compiler_lock:
            if args not in dispatcher.overloads:
                dispatcher.compile(signature)
                dispatcher.disable_compile()
    return dispatcher


def abi_compiled(law: Any) -> Any:
    """``law`` (from :func:`compile_law`) with :data:`LAW_SIGNATURE` compiled
    (:func:`compiled_to`), so that passing it to a loop compiled for :data:`LAW_TYPE` finds its
    compiled code."""
    return compiled_to(law, LAW_SIGNATURE)


def fixed_tuple(a: Any, n: int) -> tuple[float, ...]:
    """The first ``n`` entries of the array ``a`` as a tuple (``n`` a constant).

    A law reads its gains and the nominal model into tuples before its loop over lanes: values
    in registers, where loads from arrays would be repeated per lane (LLVM cannot prove the
    law's stores leave them unchanged) and keep the loop from vectorising. Works compiled and in
    plain Python (``NUMBA_DISABLE_JIT=1``).
    """
    return tuple(float(x) for x in a[:n])


@overload(fixed_tuple, prefer_literal=True)
def _fixed_tuple_compiled(a: Any, n: Any) -> Any:
    def impl(a: Any, n: Any) -> Any:
        return to_fixed_tuple(a, n)  # type: ignore[call-arg]

    return impl


#: bytes of a cache line, and the doubles in one
CACHE_LINE = 64
_LINE = CACHE_LINE // 8


def constants_at(n_g: int) -> int:
    """Where a law's constants start in ``Controller.law_gains()`` after ``n_g`` packed gains
    (its ``G_CONSTANTS``): ``n_g`` rounded up to a whole cache line of doubles, which
    ``law_gains()`` allocates on a cache line, so the constants start on one too. Unaligned
    after asmc-nn's 41 gains, the network's passes took 2-6 % longer (``python
    benchmarks/bench_network.py``, the constants' alignment)."""
    return -(-int(n_g) // _LINE) * _LINE


def aligned_vector(n: int) -> Any:
    """An uninitialised float64 vector of length ``n`` whose data starts on a cache line."""
    buf = np.empty(n + _LINE)
    k = ((-buf.ctypes.data) % CACHE_LINE) // 8
    return buf[k:k + n]


@njit(cache=True)
def require_constants(gains: Any, at: int, n: int) -> None:
    """Raise unless ``gains`` holds ``n`` constants from ``at`` (a law's ``G_CONSTANTS``,
    :func:`constants_at`) on: a law with constants called with ``Gains.pack()`` alone, instead
    of ``Controller.law_gains()``, stops here rather than reading past the vector's end."""
    if gains.shape[0] < at + n:
        raise ValueError("the law's gains vector ends before its constants (a network's "
                         "centres, a rule base): call the law with Controller.law_gains(), the "
                         "packed gains followed by Controller.constants(), not Gains.pack() "
                         "alone")


@njit(cache=True, inline="always")
def triple(a: Any, i: int) -> tuple[float, float, float]:
    """(a[i], a[i + 1], a[i + 2]): a per-joint gain at offset ``i`` of the packed gains, read
    once before a law's loop over lanes (values in registers, as :func:`fixed_tuple`)."""
    return (a[i], a[i + 1], a[i + 2])
