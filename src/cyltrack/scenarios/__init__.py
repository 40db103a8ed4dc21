"""Scenarios: TOML files (package data under ``cyltrack/data/scenarios``) → validated runs.

A scenario's id is its file's path without ``.toml``: ``paper/constant@1`` is
``data/scenarios/paper/constant@1.toml``; the version is in the name, so a changed definition is a
new file (``@2``) and an old result stays reproducible. ``get("paper/constant")`` (no version)
is the highest version shipped. Each file states, with a TOML comment, every choice the paper
left open. The format is :mod:`cyltrack.scenarios.schema` (``json_schema()``,
``cyltrack scenarios --schema``); any error gives one :class:`ScenarioError` naming the file, the
key and the constraint, and nothing runs.

=======================  =================================================================
id                       what
=======================  =================================================================
paper/constant@1         q_d = (π/3, π/2, π) as printed, from rest at 0; 2 s; exact model
paper/uncertain@1        seeded band-limited multisine (seed 2025, 1 Hz, amplitude 1); 5 s
paper/sinusoid@1         θ1 = q2 = q3 = sin(2πt) as printed, from rest at 0; 5 s
paper/disturbance@1      the sinusoid + a 200 N step on joint 3 from t = 0.5 s; 5 s
physical/constant@1      (π/3, 0.5, 0.75) from home (0, 0.1, 0.35), actuator limits; 2 s
physical/sinusoid@1      (0, 0.375, 0.6) + (π/6, 0.15, 0.15)·sin(2πt), actuator limits; 5 s
physical/mismatch@1      physical sinusoid, masses and I3 +30 %, friction the model lacks; 20 s;
                         unsaturated
physical/mismatch@2      the same under the actuator limits (saturation "arm"); 20 s
physical/payload@1       physical sinusoid carrying a 2 kg tip payload the model lacks; 10 s
physical/friction@1      physical sinusoid, friction the model lacks (only); 10 s
physical/noise@1         physical sinusoid, encoder-like noise on measured q and q̇; 5 s
physical/disturbance@1   physical sinusoid + a 30 N step on joint 3 from t = 0.5 s; 5 s
=======================  =================================================================

The paper scenarios run as printed: no joint or actuator limits.
"""

from __future__ import annotations

from pathlib import Path

from cyltrack.scenarios.loader import Scenario, ScenarioError, load, lookup, parse, shipped
from cyltrack.scenarios.schema import ScenarioFile, json_schema

#: every shipped scenario, by id
SCENARIOS: dict[str, Scenario] = shipped()

#: the paper's four scenarios, in the paper's order
PAPER: tuple[str, ...] = tuple(k for k in ("paper/constant@1", "paper/uncertain@1",
                                            "paper/sinusoid@1", "paper/disturbance@1")
                               if k in SCENARIOS)


def get(scenario_id: str) -> Scenario:
    """A shipped scenario by id, with or without ``@version`` (without: the highest version)."""
    return lookup(SCENARIOS, scenario_id)


def resolve(spec: str | Path) -> Scenario:
    """A scenario from an id or a path to a TOML file (a path ends in ``.toml`` or exists)."""
    s = str(spec)
    if s.endswith(".toml") or Path(s).is_file():
        return load(s)
    return get(s)


def ids() -> tuple[str, ...]:
    """The shipped scenario ids."""
    return tuple(SCENARIOS)


__all__ = ["PAPER", "SCENARIOS", "Scenario", "ScenarioError", "ScenarioFile", "get", "ids",
           "json_schema", "load", "parse", "resolve"]
