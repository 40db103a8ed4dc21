"""How many threads numpy's OpenBLAS may use, for the length of a ``with`` block.

A tall, skinny LAPACK call, such as the SVD of a neural law's regressor over a run (20001 × 51
for ``physical/mismatch``), gains nothing from a second thread, and on a shared 2-vCPU machine
OpenBLAS's threads wait on each other: ``cyltrack run physical/mismatch``'s two such SVDs took
0.4-0.9 s each threaded against 0.02-0.07 s on one thread (AMD EPYC, load 2.5-4, cProfile of
the command). The thread count is process-wide state of the library; :func:`blas_threads` sets
it and puts the previous count back.

numpy's wheels load OpenBLAS with a symbol prefix and suffix that depend on the build
(``scipy_openblas_set_num_threads64_``); the library is found among the files this process has
mapped (``/proc/self/maps``, Linux). Where none is found (another BLAS, another system) the
block runs unchanged.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
from collections.abc import Callable, Iterator

# (prefix, suffix) of the thread-count functions in the OpenBLAS builds numpy and scipy ship
_SYMBOLS = (("scipy_openblas", "64_"), ("scipy_openblas", ""), ("openblas", "64_"),
            ("openblas", ""))


@functools.cache
def openblas_threads() -> tuple[Callable[[], int], Callable[[int], None]] | None:
    """(get, set) of the OpenBLAS numpy loaded, or None where there is none to find."""
    import numpy  # noqa: F401  (it maps its BLAS when imported)

    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as f:
            paths = sorted({line.split()[-1] for line in f
                            if "openblas" in line.lower() and line.split()[-1].startswith("/")})
    except OSError:
        return None
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for pre, suf in _SYMBOLS:
            get = getattr(lib, f"{pre}_get_num_threads{suf}", None)
            put = getattr(lib, f"{pre}_set_num_threads{suf}", None)
            if get is not None and put is not None:
                get.restype, get.argtypes = ctypes.c_int, []
                put.restype, put.argtypes = None, [ctypes.c_int]
                return get, put
    return None


@contextlib.contextmanager
def blas_threads(n: int) -> Iterator[None]:
    """Run the block with OpenBLAS on at most ``n`` threads (an int >= 1), then restore it."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"n: expected an int >= 1 (BLAS threads), got {n!r}")
    fns = openblas_threads()
    if fns is None:
        yield
        return
    get, put = fns
    before = get()
    put(min(n, before))
    try:
        yield
    finally:
        put(before)
