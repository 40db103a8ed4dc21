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


def test_make_imports_only_the_law_it_is_asked_for() -> None:
    got = _run("import sys, cyltrack as ct; ct.control.make('smc'); "
               "print(sorted(m.rsplit('.', 1)[1] for m in sys.modules "
               "if m.startswith('cyltrack.control.')))")
    # smc.py and what it builds on; none of the other nine laws (the sampled-data check loads
    # on the first run)
    assert got == "['abi', 'base', 'sliding', 'smc']"


def test_the_registry_and_the_classes_agree_by_name() -> None:
    from cyltrack import control

    assert len(control.REGISTRY) == 10 and control.names()[:10] == tuple(control.REGISTRY)
    for name, cls in control.REGISTRY.items():
        assert cls.name == name
        assert getattr(control, cls.__name__) is cls
    assert set(control.__all__) >= {cls.__name__ for cls in control.REGISTRY.values()}
    try:
        control.NoSuchLaw  # type: ignore[attr-defined]  # noqa: B018
    except AttributeError as exc:
        assert "NoSuchLaw" in str(exc)
    else:  # pragma: no cover
        raise AssertionError("expected AttributeError")
