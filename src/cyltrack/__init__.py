"""cyltrack: trajectory-tracking control of a cylindrical (R-P-P) manipulator.

The consistent model and corrected laws are the default; the paper's printed model and laws are
kept as audited variants (see ``cyltrack audit``).

The names below are loaded on first use (PEP 562), so ``import cyltrack`` costs little: numba and
the compiled code load when a model, law or simulation is first touched, and each compiled
function when it is first called.
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING, Any

# first: it keys numba's on-disk cache to this package's source before any compiled module loads
from cyltrack import _cache  # noqa: F401  # isort: skip

if TYPE_CHECKING:
    from cyltrack import control, metrics, reference
    from cyltrack.model import ArmParameters, CylindricalArm, PaperArm
    from cyltrack.sim import DivergenceError, Result
    from cyltrack.sim.batch import simulate_batch
    from cyltrack.sim.result import BatchResult
    from cyltrack.sim.simulate import simulate

try:
    __version__ = version("cyltrack")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

#: public name → the module that defines it
_LAZY = {
    "control": "cyltrack.control", "metrics": "cyltrack.metrics",
    "reference": "cyltrack.reference",
    "ArmParameters": "cyltrack.model", "CylindricalArm": "cyltrack.model",
    "PaperArm": "cyltrack.model",
    "DivergenceError": "cyltrack.sim", "Result": "cyltrack.sim", "simulate": "cyltrack.sim",
    "simulate_batch": "cyltrack.sim.batch", "BatchResult": "cyltrack.sim.result",
    # the subpackages a user reaches as ct.<name> (imported on first use: each costs time)
    "scenarios": "cyltrack.scenarios", "sweep": "cyltrack.sweep", "margins": "cyltrack.margins",
    "stats": "cyltrack.stats", "printing": "cyltrack.printing", "report": "cyltrack.report",
    "runtime": "cyltrack.runtime",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'cyltrack' has no attribute {name!r}")
    mod = importlib.import_module(module)
    value = mod if module == f"cyltrack.{name}" else getattr(mod, name)
    globals()[name] = value  # found directly from now on
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = ["ArmParameters", "BatchResult", "CylindricalArm", "DivergenceError", "PaperArm",
           "Result", "__version__", "control", "metrics", "reference", "simulate",
           "simulate_batch"]
