"""cyltrack: trajectory-tracking control of a cylindrical (R-P-P) manipulator.

The consistent model and corrected laws are the default; the paper's printed model and laws are
kept as audited variants (see ``cyltrack audit``).
"""

from importlib.metadata import PackageNotFoundError, version

# first: it keys numba's on-disk cache to this package's source before any compiled module loads
from cyltrack import _cache  # noqa: F401  # isort: skip
from cyltrack import control, metrics, reference
from cyltrack.model import ArmParameters, CylindricalArm, PaperArm
from cyltrack.sim import DivergenceError, Result, simulate
from cyltrack.sim.batch import simulate_batch

try:
    __version__ = version("cyltrack")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = ["ArmParameters", "CylindricalArm", "DivergenceError", "PaperArm", "Result",
           "__version__", "control", "metrics", "reference", "simulate", "simulate_batch"]
