"""The network's vectorisable exponential and feature layout against plain numpy."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from cyltrack.control.rbf import (
    N_IN,
    PAD,
    centres_view,
    exp_neg,
    features_k,
    nn_state,
    outputs_k,
    padded,
    rbf_centres,
    weights_view,
)


@settings(max_examples=300, deadline=None)
@given(y=st.floats(0.0, 1e6))
def test_exp_neg_matches_the_library_exponential(y: float) -> None:
    ref = math.exp(-y)
    got = exp_neg(y)
    assert abs(got - ref) <= 1e-12 * ref + 1e-300


def test_exp_neg_on_a_dense_grid_and_its_ends() -> None:
    ys = np.concatenate([np.linspace(0.0, 60.0, 60001), np.linspace(60.0, 745.0, 2001)])
    got = np.array([exp_neg(y) for y in ys])
    rel = np.abs(got - np.exp(-ys)) / np.exp(-ys)
    assert rel.max() < 1e-12
    assert exp_neg(0.0) == 1.0
    assert exp_neg(800.0) == 0.0 and exp_neg(1e300) == 0.0


def test_features_and_outputs_equal_the_scalar_formula() -> None:
    """The vectorised features and outputs (padded to PAD centres, sums reassociated) against
    the plain formulas, for centre counts below, at and above a multiple of PAD."""
    rng = np.random.default_rng(4)
    for n in (1, 7, 8, 50, 53):
        state = nn_state(n, 2)
        m = padded(n)
        assert m % PAD == 0 and n <= m < n + PAD
        c = rbf_centres(n, 2)
        np.testing.assert_array_equal(centres_view(state, n), c.T)
        x = rng.uniform(-2, 2, N_IN)
        W = rng.standard_normal((n, 3))
        weights_view(state, n)[...] = W.T
        ox = 3 * m + N_IN * m + m
        state[ox:ox + N_IN] = x
        b = 1.7
        features_k(state, m, 0.5 / b**2)
        phi = np.array([math.exp(-np.sum((x - c[i]) ** 2) / (2 * b**2)) for i in range(n)])
        stored = state[3 * m + N_IN * m:3 * m + N_IN * m + m]
        np.testing.assert_allclose(stored[:n], phi, rtol=1e-12, atol=0)
        assert np.all(stored[n:] == 0.0)  # the padding centres contribute nothing
        # a sum of n terms in any order is within γ_n Σ|terms| of the exact one, γ_n = nu/(1 − nu)
        # with u the unit round-off (Higham, Accuracy and Stability of Numerical Algorithms, §4.2)
        u = np.finfo(float).eps / 2
        gamma_n = m * u / (1 - m * u)
        for j in range(3):
            terms = W[:, j] * stored[:n]
            got = outputs_k(state, m)[j]
            assert abs(got - math.fsum(terms)) <= gamma_n * np.sum(np.abs(terms))
