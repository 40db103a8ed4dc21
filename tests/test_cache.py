"""numba's on-disk cache cannot serve code compiled from an older cyltrack (``cyltrack/_cache``).

The end-to-end test edits a constant in ``model/params.py`` that ``model/dynamics.py`` compiles
in, on a copy of the package: numba's own cache keeps the old value (it only checks
``dynamics.py``); the package's keyed cache gives what a fresh compile gives.
"""

from __future__ import annotations

import importlib
import json
import os
import pkgutil
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numba
import pytest

import cyltrack
from cyltrack import _cache

PACKAGE = Path(cyltrack.__file__).parent

# ``import cyltrack`` compiles every control law (a minute on an empty cache), so the probe
# imports the package's modules under a bare package object instead, doing first what
# ``cyltrack/__init__`` does first (importing ``_cache``) unless asked for numba's default.
_PROBE = """
import json, sys, types
mode, package_dir = sys.argv[1], sys.argv[2]
package = types.ModuleType("cyltrack")
package.__path__ = [package_dir]
sys.modules["cyltrack"] = package
if mode == "keyed":
    from cyltrack import _cache
import numpy as np
from cyltrack.model import dynamics
kernel = dynamics.gravity2_s
value = kernel(np.arange(32.0))
stats = kernel.stats
print(json.dumps({"value": value, "hits": sum(stats.cache_hits.values()),
                  "path": stats.cache_path}))
"""

# appended to params.py: swaps two constants that gravity2_s reads, whatever their values
_EDIT = "\nP_G, P_MP = P_MP, P_G\n"


def _copy_package(dest: Path) -> Path:
    shutil.copytree(PACKAGE, dest / "cyltrack", ignore=shutil.ignore_patterns("__pycache__"))
    return dest / "cyltrack"


def _start(mode: str, package_dir: Path, cache_base: Path) -> subprocess.Popen[str]:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(PYTHONPATH=str(package_dir.parent), CYLTRACK_CACHE_DIR=str(cache_base))
    return subprocess.Popen([sys.executable, "-c", _PROBE, mode, str(package_dir)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _run(*procs: subprocess.Popen[str]) -> list[dict]:
    """Wait for the probes (started together: they run in parallel) and parse their output."""
    results = []
    for proc in procs:
        try:
            out, err = proc.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise
        assert proc.returncode == 0, err
        results.append(json.loads(out))
    return results


def test_an_edit_in_another_module_is_never_served_stale(tmp_path: Path) -> None:
    keyed = _copy_package(tmp_path / "keyed")
    plain = _copy_package(tmp_path / "plain")
    unchanged = _copy_package(tmp_path / "unchanged")
    base, fresh = tmp_path / "cache", tmp_path / "fresh-cache"

    before, plain_before, _ = _run(_start("keyed", keyed, base), _start("numba", plain, base),
                                   _start("keyed", unchanged, base))
    for pkg in (keyed, plain):
        with open(pkg / "model" / "params.py", "a") as f:
            f.write(_EDIT)
    after, truth, plain_after, again = _run(
        _start("keyed", keyed, base), _start("keyed", keyed, fresh), _start("numba", plain, base),
        _start("keyed", unchanged, base))

    assert truth["value"] != before["value"], "the edit must change the kernel's result"
    # the hazard is real: numba's own cache (the copy's __pycache__) serves the old constant
    assert plain_after["hits"] == 1 and plain_after["value"] == plain_before["value"]
    # the keyed cache compiles the edited source afresh, in a directory of its own
    assert after["hits"] == 0 and after["value"] == truth["value"]
    assert Path(after["path"]).parent != Path(before["path"]).parent
    assert Path(after["path"]).is_relative_to(base)
    # and an unchanged tree reuses what it compiled
    assert again["hits"] == 1 and again["value"] == before["value"]


def test_key_changes_with_any_source_file_only(tmp_path: Path) -> None:
    pkg = _copy_package(tmp_path)
    key = _cache.source_key(str(pkg), "1.0")
    assert _cache.source_key(str(pkg), "1.0") == key
    assert _cache.source_key(str(pkg), "1.1") != key
    sources = [Path(p) for _, p in _cache.package_sources(str(pkg))]
    assert len(sources) == len(list(PACKAGE.rglob("*.py")))
    for path in sources:
        data = path.read_bytes()
        path.write_bytes(data + b" ")
        assert _cache.source_key(str(pkg), "1.0") != key, path
        path.write_bytes(data)
    assert _cache.source_key(str(pkg), "1.0") == key
    # a file renamed, or a module added, is a different package
    first = sources[0]
    first.rename(first.with_name("renamed_" + first.name))
    assert _cache.source_key(str(pkg), "1.0") != key
    first.with_name("renamed_" + first.name).rename(first)
    (pkg / "new_module.py").write_text("")
    assert _cache.source_key(str(pkg), "1.0") != key
    (pkg / "new_module.py").unlink()
    # what numba and Python write, and data files, are not source
    (pkg / "__pycache__").mkdir(exist_ok=True)
    (pkg / "__pycache__" / "stale.py").write_text("x = 1")
    (pkg / "notes.txt").write_text("x")
    assert _cache.source_key(str(pkg), "1.0") == key


def test_every_compiled_function_of_the_package_uses_the_keyed_cache() -> None:
    """``_cache`` ran before any compiled module was imported (``cyltrack/__init__``'s order),
    and modules loaded later (``import cyltrack`` loads them on first use) use the key too."""
    if _cache.CACHE_DIR is None:
        pytest.skip("no writable cache directory here: numba's default is in use")
    import cyltrack

    for info in pkgutil.walk_packages(cyltrack.__path__, "cyltrack."):
        importlib.import_module(info.name)
    assert numba.config.CACHE_DIR == _cache.CACHE_DIR
    paths = {name: obj.stats.cache_path
             for mod_name, mod in list(sys.modules.items())
             if mod_name == "cyltrack" or mod_name.startswith("cyltrack.")
             for name, obj in vars(mod).items()
             if isinstance(obj, numba.core.dispatcher.Dispatcher) and obj.stats.cache_path}
    assert len(paths) > 10
    outside = {n: p for n, p in paths.items() if not p.startswith(_cache.CACHE_DIR + os.sep)}
    assert not outside


def test_cache_base_order() -> None:
    home = os.path.expanduser("~")
    assert _cache.cache_base({"CYLTRACK_CACHE_DIR": "/c", "XDG_CACHE_HOME": "/x"}, "/n") == "/c"
    assert _cache.cache_base({"XDG_CACHE_HOME": "/x"}, "/n") == os.path.join("/n", "cyltrack")
    assert _cache.cache_base({"XDG_CACHE_HOME": "/x"}, "") == os.path.join("/x", "cyltrack")
    assert _cache.cache_base({}, "") == os.path.join(home, ".cache", "cyltrack")
    assert _cache.cache_base({"CYLTRACK_CACHE_DIR": "rel"}, "") == os.path.abspath("rel")


def test_prune_removes_only_old_sibling_keys(tmp_path: Path) -> None:
    now = time.time()
    old = now - 30 * 86400
    names = ["numba-" + "a" * 16, "numba-" + "b" * 16, "numba-" + "c" * 16, "numba-other",
             "mine"]
    for name in names:
        (tmp_path / name).mkdir()
        os.utime(tmp_path / name, (old, old))
    os.utime(tmp_path / names[1], (now, now))  # recently used by another tree
    (tmp_path / ("numba-" + "d" * 16)).write_text("a file, not a cache")
    os.utime(tmp_path / ("numba-" + "d" * 16), (old, old))

    removed = _cache.prune(str(tmp_path), names[2], now, 14 * 86400)

    assert removed == [str(tmp_path / names[0])]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [*names[1:], "numba-" + "d" * 16])
    assert _cache.prune(str(tmp_path / "missing"), names[2], now, 0) == []
