"""Shared test helpers: seeded generators and a record of the figures tests measure.

A test that measures something the project quotes (e.g. the largest discrepancy against an
independent dynamics engine) calls the ``record_figure`` fixture; the figures are printed at the
end of the run in a "measured figures" section, so they show without ``-s``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

#: name → formatted value, filled by ``record_figure`` during the session.
MEASURED: dict[str, str] = {}


@pytest.fixture
def rng() -> np.random.Generator:
    """A generator with a fixed seed: every test run draws the same numbers."""
    return np.random.default_rng(20250104)


@pytest.fixture
def record_figure() -> Callable[[str, float], None]:
    """``record_figure(name, value)`` stores a measured figure for the end-of-run summary."""

    def record(name: str, value: float) -> None:
        MEASURED[name] = f"{value:.3e}"
        print(f"{name}: {value:.3e}")

    return record


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    if not MEASURED:
        return
    terminalreporter.section("measured figures")
    width = max(len(k) for k in MEASURED)
    for name, value in MEASURED.items():
        terminalreporter.write_line(f"{name:<{width}}  {value}")


@pytest.fixture(scope="session")
def dask_cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    """A real external Dask cluster (``dask scheduler`` and two ``dask worker`` processes on
    127.0.0.1, see ``dask_cluster.py``), shared by the tests that do not harm it."""
    from dask_cluster import external_cluster

    with external_cluster(tmp_path_factory.mktemp("dask")) as cluster:
        yield cluster
