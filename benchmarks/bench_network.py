"""The RBF network's two passes per lane: what the layout and code-generation choices buy.

Run: ``python benchmarks/bench_network.py [--repeat 30]``. Times ``features_k`` + ``adapt_k``
(``cyltrack.control.rbf``) per lane and period over the package's lanes a group
(``cyltrack.sim.engine.LANES``), the default network (50 centres), in six comparisons, each
pair interleaved in one process and the best of ``--repeat`` kept (this machine's load swings
±20 % between runs; interleaving makes both sides see the same):

- the state on a cache line (``cyltrack.sim.engine.aligned_rows``, what the engine allocates)
  against the same state 32 bytes off, where half of numpy's and numba's allocations land;
- ``padded(50)`` stored centres (64 with AVX-512, ``PAD`` = 32, the vectoriser's 4 × 8 per
  iteration; 52 without, ``PAD`` = 4) against 56 (a multiple of 8), both on a cache line;
- the centres stored once for the group (as the package does, after the gains) against a copy
  per lane (as the lane's state held them before), both on a cache line;
- the centres' s-coordinates 0, as the orbit places them (the default: the pass skips those
  three terms), against the hypercube's, all nine summed;
- the constants block on a cache line against 8 bytes past one, where ``law_gains()`` puts it
  for asmc-nn (41 packed gains before it);
- the feature pass as shipped (marked for 512-bit vectors) against the same loop written here
  without the mark (LLVM's default width for this CPU), both on a cache line.

Times are this thread's CPU time (``time.thread_time``): another process's load takes no time
from them.
"""

from __future__ import annotations

import argparse
import math
import time
import types
from collections.abc import Callable

import numpy as np
from numba import njit

from cyltrack.control import rbf
from cyltrack.control.rbf import (
    _FAST,
    FAR,
    N_IN,
    adapt_k,
    features_k,
    network_layout,
    nn_constants,
    nn_state,
    padded,
    rbf_centres,
)
from cyltrack.sim.engine import CACHE_LINE, LANES, aligned_rows

N_CENTRES = 50
_X = (0.1, 0.2, -0.3, 0.01, 0.02, 0.03, 0.1, 0.2, 0.3)


@njit
def _no_mark() -> None:
    pass


# features_k's own code, compiled again with the 512-bit mark replaced by nothing: the reference
# for the vector width (the same loop, not a copy of it)
features_unmarked = njit(fastmath=_FAST)(types.FunctionType(
    features_k.py_func.__code__, {**vars(rbf), "_wide_vectors": _no_mark}, "features_unmarked"))


def _runner(features: Callable[..., None]) -> Callable[..., None]:
    @njit
    def run(state, cst, periods, n):  # type: ignore[no-untyped-def]
        # cst: one row of constants (the centres) shared by the lanes, or one row per lane
        for p in range(periods):
            for lane in range(state.shape[0]):
                x = (_X[0], _X[1], _X[2], _X[3], _X[4], _X[5], 0.1 * math.sin(1e-3 * p + lane),
                     _X[7], _X[8])
                features(state, lane, n, cst[lane if cst.shape[0] > 1 else 0], 0, 0.05, x)
                adapt_k(state, lane, n, (0.999, 0.999, 0.999), (1e-3, 1e-3, 1e-3))

    return run  # type: ignore[no-any-return]


def lane_state(m: int, offset_bytes: int, per_lane: bool = False, s_free: bool = True,
               constants_offset: int = 0) -> tuple[np.ndarray, np.ndarray, int]:
    """LANES rows of the default network's state stored with m centres (m a multiple of 4,
    ≥ 50), starting ``offset_bytes`` past a cache line, and its constants (the centres): one
    row the lanes share, as the package stores them, or with ``per_lane`` a copy per lane, as
    it did before; the centres' s-coordinates 0, as the orbit places them (the default), or
    with ``s_free=False`` the hypercube's; the constants ``constants_offset`` doubles past a
    cache line (``law_gains()`` puts them after the packed gains, 41 doubles for asmc-nn);
    returns (state, constants, m)."""
    placed = rbf_centres(N_CENTRES, 0)
    if s_free:
        placed = placed.copy()
        placed[:, 6:] = 0.0
    if m == padded(N_CENTRES):
        one, cst = nn_state(N_CENTRES), nn_constants(N_CENTRES, 0, centres=placed)
    else:  # the same layout as nn_state and nn_constants, with m stored centres
        lay = network_layout(m)
        one = np.zeros(lay.size)
        c = np.full((N_IN, m), FAR)
        c[:, :N_CENTRES] = placed.T
        cst = np.zeros(lay.n_const)
        cst[lay.c:lay.c_sq] = c.ravel()
        cst[lay.c_sq:lay.s_free] = np.sum(c * c, axis=0)
        cst[lay.s_free] = float(s_free)
    k = offset_bytes // 8
    buf = aligned_rows(1, LANES * one.shape[0] + k)
    state = buf[0, k:].reshape(LANES, one.shape[0])
    state[...] = one
    assert state.ctypes.data % CACHE_LINE == offset_bytes
    rows = aligned_rows(LANES if per_lane else 1, constants_offset + cst.shape[0])[
        :, constants_offset:]
    rows[...] = cst
    return state, rows, m


def compare(label: str,
            cases: dict[str, tuple[Callable[..., None], np.ndarray, np.ndarray, int]],
            repeat: int, periods: int = 200) -> None:
    for run, st, cst, m in cases.values():
        run(st, cst, 5, m)
    best = dict.fromkeys(cases, math.inf)
    for _ in range(repeat):
        for name, (run, st, cst, m) in cases.items():
            t0 = time.thread_time()
            run(st, cst, periods, m)
            best[name] = min(best[name], time.thread_time() - t0)
    print(label)
    for name, b in best.items():
        print(f"  {name:34s} {b / periods / LANES * 1e9:7.1f} ns per lane and period")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=30)
    a = ap.parse_args()
    shipped, unmarked = _runner(features_k), _runner(features_unmarked)
    m = padded(N_CENTRES)
    compare(f"state alignment ({m} stored centres)",
            {"on a cache line": (shipped, *lane_state(m, 0)),
             "32 bytes off": (shipped, *lane_state(m, 32))}, a.repeat)
    compare("stored centre count (on a cache line)",
            {f"{m} (PAD = {rbf.PAD})": (shipped, *lane_state(m, 0)),
             "56 (a multiple of 8)": (shipped, *lane_state(56, 0))}, a.repeat)
    compare(f"the centres ({m} stored, on a cache line)",
            {"one copy the lanes share (shipped)": (shipped, *lane_state(m, 0)),
             "a copy per lane": (shipped, *lane_state(m, 0, per_lane=True))}, a.repeat)
    compare(f"the centres' s-coordinates ({m} stored, on a cache line)",
            {"0, as on the orbit (the default)": (shipped, *lane_state(m, 0)),
             "the hypercube's (nine terms)": (shipped, *lane_state(m, 0, s_free=False))},
            a.repeat)
    compare(f"the constants' alignment ({m} stored)",
            {"on a cache line": (shipped, *lane_state(m, 0)),
             "8 bytes past one (asmc-nn's: 41 gains before)":
                 (shipped, *lane_state(m, 0, constants_offset=41))}, a.repeat)
    compare(f"vector width of the feature pass ({m} stored centres, on a cache line)",
            {"marked for 512 bits (shipped)": (shipped, *lane_state(m, 0)),
             "unmarked (LLVM's default)": (unmarked, *lane_state(m, 0))}, a.repeat)


if __name__ == "__main__":
    main()
