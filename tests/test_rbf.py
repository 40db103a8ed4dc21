"""The network's vectorisable exponential, its features and its update against the plain
formulas."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import mpmath
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

import cyltrack as ct
from cyltrack.control.rbf import (
    _FAST,
    EXP_POLY,
    N_IN,
    PAD,
    Y_MAX,
    adapt_k,
    centres_view,
    exp_neg,
    features_k,
    network_layout,
    nn_constants,
    nn_state,
    padded,
    rbf_centres,
    weights_view,
)


@settings(max_examples=300, deadline=None)
@given(y=st.floats(-708.0, 1e6))
def test_exp_neg_matches_the_library_exponential(y: float) -> None:
    ref = math.exp(-y)
    got = exp_neg(y)
    assert abs(got - ref) <= 1e-12 * ref + 1e-300


def test_exp_neg_on_a_dense_grid_and_its_ends() -> None:
    ys = np.concatenate([np.linspace(-708.0, 0.0, 7081), np.linspace(0.0, 60.0, 60001),
                         np.linspace(60.0, Y_MAX, 2001)])
    got = np.array([exp_neg(y) for y in ys])
    rel = np.abs(got - np.exp(-ys)) / np.exp(-ys)
    assert rel.max() < 5e-16  # the docstring's bound (Estrin's scheme: 4.3e-16 measured)
    assert exp_neg(0.0) == 1.0
    # beyond Y_MAX, exp_neg is 0 where exp(−y) is below 3.31e-308: the most it drops
    assert math.exp(-Y_MAX) < 3.31e-308
    for y in (np.nextafter(Y_MAX, np.inf), 745.0, 800.0, 1e300, math.inf):
        assert exp_neg(y) == 0.0


@njit(fastmath=_FAST)
def _exp_neg_fast_pass(y: np.ndarray, out: np.ndarray) -> None:
    for i in range(y.shape[0]):
        out[i] = exp_neg(y[i])


def test_exp_neg_within_its_bound_where_the_network_runs_it() -> None:
    """Inlined into a loop compiled with the network passes' flags (reassociation, contraction:
    ``_FAST``), as :func:`features_k` runs it, exp_neg keeps the 5e-16 bound on the same grid
    as the plain one."""
    ys = np.concatenate([np.linspace(-708.0, 0.0, 7081), np.linspace(0.0, 60.0, 60001),
                         np.linspace(60.0, Y_MAX, 2001)])
    got = np.empty_like(ys)
    _exp_neg_fast_pass(ys, got)
    rel = np.abs(got - np.exp(-ys)) / np.exp(-ys)
    assert rel.max() < 5e-16


def test_exp_neg_plain_python_is_the_compiled_function() -> None:
    """The pure-Python path (``NUMBA_DISABLE_JIT=1``) computes the same bits: its int64 wrap
    in the exponent field is emulated exactly."""
    for y in np.concatenate([np.linspace(-708.0, 710.0, 14181), [Y_MAX, 1e300]]):
        assert exp_neg.py_func(float(y)) == exp_neg(float(y))


def test_exp_poly_is_the_chebyshev_interpolant_it_says() -> None:
    """EXP_POLY recomputed independently: the degree-11 interpolant of exp at the 12 Chebyshev
    nodes of ±1.0001 ln 2/2, solved at 60 digits, rounded to double, is the stored polynomial to
    within one ulp per coefficient; and at 60 digits it is within 1e-17 of exp on its interval."""
    with mpmath.workdps(60):
        h = mpmath.mpf("1.0001") * mpmath.log(2) / 2
        nodes = [h * mpmath.cos((2 * k + 1) * mpmath.pi / 24) for k in range(12)]
        vander = mpmath.matrix([[x**j for j in range(12)] for x in nodes])
        coef = mpmath.lu_solve(vander, mpmath.matrix([mpmath.exp(x) for x in nodes]))
        ours = [float(coef[j]) for j in range(12)]
        grid = [h * (2 * mpmath.mpf(i) / 400 - 1) for i in range(401)]
        approx_err = max(abs(mpmath.polyval(list(reversed(coef)), x) / mpmath.exp(x) - 1)
                         for x in grid)
    assert len(EXP_POLY) == 12
    for j, (got, want) in enumerate(zip(EXP_POLY, ours, strict=True)):
        assert abs(got - want) <= np.spacing(abs(want)), j
    assert approx_err < 1e-17


def _lane_state(n: int, lanes: int) -> np.ndarray:
    return np.stack([nn_state(n)] * lanes)


def test_features_equal_the_scalar_formula() -> None:
    """φ from the expanded, vectorised pass against exp(−‖x − c‖²/(2b²)) summed directly, for
    centre counts below, at and above a multiple of PAD, in a middle lane of a 2-D state; for
    hypercube centres (all nine terms summed) and for centres with s = 0, as the orbit places
    them (the constants block's ``s_free``: the s-terms skipped), some of them fewer than the
    stored count (the rest at FAR), with inputs whose s-part is not small."""
    rng = np.random.default_rng(4)
    for n in (1, 7, 8, 50, 53):
        m = padded(n)
        assert m % PAD == 0 and n <= m < n + PAD
        lay = network_layout(m)
        on_orbit = rbf_centres(n, 5)[: max(1, n - 3)].copy()
        on_orbit[:, 6:] = 0.0
        for c, s_free in ((rbf_centres(n, 2), 0.0), (on_orbit, 1.0)):
            state = _lane_state(n, 3)
            k = c.shape[0]
            # the constants block after some other gains, as a law's gains vector holds it
            block = nn_constants(n, 2, centres=c)
            cst = np.concatenate([np.full(5, np.nan), block])
            assert block.shape[0] == lay.n_const and block[lay.s_free] == s_free
            np.testing.assert_array_equal(centres_view(cst[5:], n)[:, :k], c.T)
            ophi = lay.phi
            assert ophi == 3 * m and state.shape[1] == 4 * m  # W, then φ; no centres per lane
            for b in (0.8, 1.7, 4.0):
                x = rng.uniform(-2, 2, N_IN)
                x[6:] *= 20.0  # a large s: the skipped terms would matter if they were not 0
                features_k(state, 1, m, cst, 5, 0.5 / b**2, tuple(float(v) for v in x))
                phi = np.array([math.exp(-math.fsum((x - c[i]) ** 2) / (2 * b**2))
                                for i in range(k)])
                stored = state[1, ophi:ophi + m]
                np.testing.assert_allclose(stored[:k], phi, rtol=1e-12, atol=1e-300)
                assert np.all(stored[k:] == 0.0)  # centres not placed and padding: nothing
            assert np.all(state[[0, 2], ophi:] == 0.0)  # the other lanes are untouched


def test_adapt_equals_the_scalar_update() -> None:
    """τ_NN with the old W within Higham's bound of the exact sum, W⁺ = aW + bφ to rounding,
    ‖W⁺‖² to its sum's bound, and the padding weights still 0."""
    rng = np.random.default_rng(7)
    u = np.finfo(float).eps / 2
    for n in (1, 7, 8, 50, 53):
        m = padded(n)
        state = _lane_state(n, 2)
        W = rng.standard_normal((3, n))
        weights_view(state[0], n)[...] = W
        ophi = network_layout(m).phi
        phi = rng.uniform(0.0, 1.0, n)
        state[0, ophi:ophi + n] = phi
        a = tuple(float(v) for v in rng.uniform(0.5, 1.0, 3))
        b = tuple(float(v) for v in rng.standard_normal(3))
        *tau, w2 = adapt_k(state, 0, m, a, b)
        # a sum of n terms in any order is within γ_n Σ|terms| of the exact one, γ_n = nu/(1 − nu)
        # (Higham, Accuracy and Stability of Numerical Algorithms, 2nd ed., §4.2)
        gamma_n = m * u / (1 - m * u)
        new = weights_view(state[0], n)
        for j in range(3):
            terms = W[j] * phi
            assert abs(tau[j] - math.fsum(terms)) <= gamma_n * np.sum(np.abs(terms))
            exact = [math.fsum([a[j] * w, b[j] * p]) for w, p in zip(W[j], phi, strict=True)]
            bound = 2 * u * (np.abs(a[j] * W[j]) + np.abs(b[j] * phi)) + u * np.abs(exact)
            assert np.all(np.abs(new[j] - exact) <= bound)
        sq = (new * new).ravel()
        assert abs(w2 - math.fsum(sq)) <= (gamma_n + 2 * u) * np.sum(sq)
        assert np.all(state[0, 0:3 * m].reshape(3, m)[:, n:] == 0.0)
        np.testing.assert_array_equal(state[1], nn_state(n))  # the other lane is untouched


_NOJIT_SCRIPT = """
import sys, numpy as np, cyltrack as ct
import numba
assert numba.config.DISABLE_JIT
res = ct.simulate(ct.CylindricalArm(), ct.control.make("asmc-nn"),
                  ct.reference.Sinusoid((1.0, 0.15, 0.15), 1.0, offset=(0.0, 0.375, 0.6)), 0.05)
np.savez(sys.argv[1], q=res.q, tau=res.tau, tau_nn1=res.diag["tau_nn1"],
         W_norm=res.diag["W_norm"])
"""


def test_network_in_plain_python_agrees_with_compiled(tmp_path: Path) -> None:
    """ASMC-NN under NUMBA_DISABLE_JIT=1 (the network's passes, exp_neg's bit tricks and the
    vector-width marker all as plain Python) against the compiled law, 50 periods: the same
    to ~1e-15 (the compiled sums are reassociated)."""
    out = tmp_path / "nojit.npz"
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    subprocess.run([sys.executable, "-c", _NOJIT_SCRIPT, str(out)], check=True, env=env,
                   timeout=300)
    py = np.load(out)
    res = ct.simulate(ct.CylindricalArm(), ct.control.make("asmc-nn"),
                      ct.reference.Sinusoid((1.0, 0.15, 0.15), 1.0, offset=(0.0, 0.375, 0.6)),
                      0.05)
    assert np.max(np.abs(py["W_norm"])) > 0  # the network did learn something
    for name, got in (("q", res.q), ("tau", res.tau), ("tau_nn1", res.diag["tau_nn1"]),
                      ("W_norm", res.diag["W_norm"])):
        ref = py[name]
        scale = np.max(np.abs(ref), axis=0)
        assert np.all(np.abs(got - ref) <= 1e-12 * scale), name


def test_orbit_centres_are_s_free_and_the_hypercube_is_not() -> None:
    """The constants block's ``s_free`` flag as the laws build it: set for centres placed on
    the reference's orbit (s = 0 there), clear for the seeded hypercube (the default before a
    run, and the printed law's)."""
    t = np.linspace(0.0, 2.0, 2001)
    ref = ct.reference.Sinusoid((0.5, 0.15, 0.15), 1.0, offset=(0.0, 0.375, 0.6))
    q_d, qd_d, _ = ref.sample(t)
    base = ct.control.make("asmc-nn")
    n = base.gains.n_centres  # type: ignore[attr-defined]
    lay = network_layout(padded(n + 1))  # the bias unit
    placed = base.for_run(t, q_d, qd_d)
    assert placed.placed == "orbit"  # type: ignore[attr-defined]
    assert placed.constants()[lay.s_free] == 1.0
    assert base.constants()[lay.s_free] == 0.0
    paper = ct.control.make("asmc-nn-paper")
    assert paper.constants()[network_layout(padded(n)).s_free] == 0.0
