"""``import cyltrack`` is cheap: names load on first use, compiled code when first called."""

from __future__ import annotations

import subprocess
import sys

import cyltrack


def _run(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, check=True)
    return out.stdout.strip()


def test_import_cyltrack_loads_neither_numba_nor_its_compiled_modules() -> None:
    got = _run("import sys, cyltrack; print(sorted(m for m in sys.modules "
               "if m == 'numba' or m.startswith(('cyltrack.control', 'cyltrack.sim'))))")
    assert got == "[]"


def test_a_name_loads_its_module_on_first_use_and_the_engine_compiles_on_first_run() -> None:
    got = _run("import cyltrack as ct; from cyltrack.sim import engine; "
               "print(ct.simulate is ct.sim.simulate, engine.rollout_one.signatures, "
               "engine.batch_rollouts.signatures)")
    assert got == "True [] []"


def test_unknown_names_raise_attribute_error_and_dir_lists_the_lazy_ones() -> None:
    try:
        cyltrack.no_such_name  # type: ignore[attr-defined]  # noqa: B018
    except AttributeError as exc:
        assert "no_such_name" in str(exc)
    else:  # pragma: no cover
        raise AssertionError("expected AttributeError")
    assert {"simulate", "simulate_batch", "BatchResult", "control"} <= set(dir(cyltrack))
