"""Monte Carlo sweeps and gain tuning (the layer "sweep"): knows nothing of plotting.

``run`` (:mod:`.montecarlo`) returns one row per rollout × joint; ``tune`` (:mod:`.tuning`)
returns the Optuna study's trials; ``parse`` (:mod:`.spec`) reads a ``--vary`` spec.
"""

from __future__ import annotations

from typing import Any

from cyltrack.sweep.montecarlo import run, summarize
from cyltrack.sweep.spec import VarySpec, parse


def tune(*args: Any, **kwargs: Any) -> Any:
    """See :func:`cyltrack.sweep.tuning.tune` (imported on call: optuna costs ~0.5 s)."""
    from cyltrack.sweep.tuning import tune as _tune

    return _tune(*args, **kwargs)


__all__ = ["VarySpec", "parse", "run", "summarize", "tune"]
