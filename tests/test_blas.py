"""cyltrack._blas: OpenBLAS's thread count for a block, restored after it."""

from __future__ import annotations

import numpy as np
import pytest

from cyltrack._blas import blas_threads, openblas_threads


def test_the_block_runs_on_one_thread_and_the_count_comes_back() -> None:
    fns = openblas_threads()
    if fns is None:
        pytest.skip("numpy's BLAS here is not an OpenBLAS this module finds")
    get, _ = fns
    before = get()
    a = np.random.default_rng(0).standard_normal((4000, 51))
    want = np.linalg.svd(a, compute_uv=False)
    with blas_threads(1):
        assert get() == 1
        got = np.linalg.svd(a, compute_uv=False)
    assert get() == before
    np.testing.assert_allclose(got, want, rtol=1e-12)
    with pytest.raises(RuntimeError), blas_threads(1):
        raise RuntimeError("inside")
    assert get() == before


@pytest.mark.parametrize("n", [0, -1, 1.0, True, "1"])
def test_a_bad_count_is_named(n: object) -> None:
    with pytest.raises(ValueError, match=r"^n: expected an int >= 1"), blas_threads(n):  # type: ignore[arg-type]
        pass
