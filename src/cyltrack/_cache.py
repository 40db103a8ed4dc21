"""Points numba's on-disk cache at a directory keyed by this package's source.

numba checks a cached function against its own source file only, yet the machine code it stores
has the globals it read frozen in: constants and inlined functions from *other* modules. Edit
``PAD`` in ``control/rbf.py`` and every cached kernel that inlined it keeps the old value. So
``cyltrack/__init__`` imports this module before any module with compiled code, and it points
numba's cache directory (read when each cached dispatcher is created; how, below) at
``<base>/numba-<key>``, where ``key`` hashes every ``.py`` file of the package and its version:
an edit anywhere in the package selects a new, empty directory; an unchanged tree (and every
worker process importing it) reuses its own.

``<base>`` is the first of: ``$CYLTRACK_CACHE_DIR``; ``<numba's cache dir>/cyltrack`` when the
user set one (``NUMBA_CACHE_DIR``: their choice of place is kept, the key still added);
``$XDG_CACHE_HOME/cyltrack``; ``~/.cache/cyltrack``. When it cannot be written, a private
directory under the system temp dir; when that fails too, numba's default is left, with a warning.
Each import marks its directory as used and removes sibling ``numba-<key>`` directories unused for
:data:`PRUNE_AFTER_DAYS` days; errors there are ignored (a removed directory only means a
recompile).

The setting is process-wide, so cached functions defined later in the process (a user's law
given to ``compile_law`` too) are stored under the key as well; numba still checks their own file.

numba is not imported here (``import cyltrack`` stays cheap): the keyed directory goes into the
environment, ``NUMBA_CACHE_DIR``, which numba reads when it is imported and again whenever it
reloads its settings, and into ``numba.config`` when numba is loaded already. Processes started
from this one inherit it, and ``CYLTRACK_CACHE_DIR`` (set to the base when unset), so a worker
running another cyltrack source keys its own directory under the same base.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import shutil
import stat
import sys
import tempfile
import time
import warnings
from collections.abc import Iterator, Mapping
from importlib.metadata import PackageNotFoundError, version
from typing import Any

#: sibling cache directories unused for this long are removed
PRUNE_AFTER_DAYS = 14

_KEYED = re.compile(r"numba-[0-9a-f]{16}")


def package_sources(package_dir: str) -> list[tuple[str, str]]:
    """``(relative path with '/', absolute path)`` of every ``.py`` file, in sorted order."""
    found: list[tuple[str, str]] = []
    for dirpath, dirnames, filenames in os.walk(package_dir):
        dirnames[:] = [d for d in dirnames if d != "__pycache__"]
        rel = os.path.relpath(dirpath, package_dir).replace(os.sep, "/")
        prefix = "" if rel == "." else rel + "/"
        found += [(prefix + f, os.path.join(dirpath, f)) for f in filenames if f.endswith(".py")]
    return sorted(found)


def source_key(package_dir: str, package_version: str) -> str:
    """16 hex digits that change when any ``.py`` file under ``package_dir`` (its bytes or its
    path) or the version changes."""
    h = hashlib.sha256(package_version.encode() + b"\0")
    for rel, path in package_sources(package_dir):
        with open(path, "rb") as f:
            data = f.read()
        # the path and the length delimit each file, so no two trees hash the same stream
        h.update(rel.encode() + b"\0" + len(data).to_bytes(8, "little") + data)
    return h.hexdigest()[:16]


def cache_base(environ: Mapping[str, str], numba_cache_dir: str) -> str:
    """The directory the keyed cache directories live in (see the module docstring), absolute:
    worker processes started elsewhere must find the same one."""
    if environ.get("CYLTRACK_CACHE_DIR"):
        base = environ["CYLTRACK_CACHE_DIR"]
    elif numba_cache_dir:
        base = os.path.join(numba_cache_dir, "cyltrack")
    else:
        xdg = environ.get("XDG_CACHE_HOME") or os.path.join("~", ".cache")
        base = os.path.join(xdg, "cyltrack")
    return os.path.abspath(os.path.expanduser(base))


def _writable_dir(path: str) -> bool:
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return False
    return os.access(path, os.W_OK | os.X_OK)


def _private_temp_base() -> str | None:
    """A per-user directory under the temp dir that only this user can write, else None.

    numba's cache files are pickles: a directory someone else could write to would let them
    run code in this process, so a shared temp dir is used only if we own it, mode 0700.
    """
    uid = os.getuid() if hasattr(os, "getuid") else None
    path = os.path.join(tempfile.gettempdir(), f"cyltrack-cache-{uid if uid is not None else 'u'}")
    try:
        os.makedirs(path, mode=0o700, exist_ok=True)
        st = os.lstat(path)
    except OSError:
        return None
    owned = uid is None or st.st_uid == uid
    private = stat.S_ISDIR(st.st_mode) and not st.st_mode & (stat.S_IWGRP | stat.S_IWOTH)
    return path if owned and private and os.access(path, os.W_OK | os.X_OK) else None


def _candidate_bases(environ: Mapping[str, str], numba_cache_dir: str) -> Iterator[str]:
    yield cache_base(environ, numba_cache_dir)
    temp = _private_temp_base()  # only made when the first choice failed
    if temp is not None:
        yield temp


def prune(base: str, keep: str, now: float, max_age_s: float) -> list[str]:
    """Remove the ``numba-<key>`` directories in ``base`` other than ``keep`` whose mtime is
    older than ``max_age_s``; return those removed. Never raises."""
    removed: list[str] = []
    try:
        entries = list(os.scandir(base))
    except OSError:
        return removed
    for entry in entries:
        if entry.name == keep or not _KEYED.fullmatch(entry.name):
            continue
        try:
            if not entry.is_dir(follow_symlinks=False):
                continue
            if now - entry.stat(follow_symlinks=False).st_mtime < max_age_s:
                continue
            shutil.rmtree(entry.path)
            removed.append(entry.path)
        except OSError:
            continue
    return removed


def _package_version() -> str:
    try:
        return version("cyltrack")
    except PackageNotFoundError:  # running from a source tree
        return "0.0.0+unknown"


def configure(environ: Mapping[str, str], numba_cache_dir: str) -> str | None:
    """Point numba's cache at this package's keyed directory and return it (None when no
    writable place was found and numba's default is left). ``numba_cache_dir`` is the user's
    own setting, read before this module changed it; ``environ`` is updated when it is
    ``os.environ`` (see the module docstring)."""
    name = "numba-" + source_key(os.path.dirname(os.path.abspath(__file__)), _package_version())
    for base in _candidate_bases(environ, numba_cache_dir):
        keyed = os.path.join(base, name)
        if _writable_dir(keyed):
            break
    else:
        warnings.warn("cyltrack: no writable cache directory; numba's default cache is used, "
                      "which can serve code compiled from an older cyltrack (see CONTRIBUTING.md)",
                      RuntimeWarning, stacklevel=2)
        return None
    with contextlib.suppress(OSError):
        os.utime(keyed)  # marks the directory as used, for other trees' pruning
    prune(base, name, time.time(), PRUNE_AFTER_DAYS * 86400.0)
    if environ is os.environ:
        os.environ["NUMBA_CACHE_DIR"] = keyed
        os.environ.setdefault("CYLTRACK_CACHE_DIR", base)
    config = _numba_config()
    if config is not None:
        config.CACHE_DIR = keyed
    return keyed


def _numba_config() -> Any:
    """numba's settings when numba is loaded, else None (it then reads the environment)."""
    return sys.modules.get("numba.core.config")


def _user_numba_cache_dir() -> str:
    config = _numba_config()
    return str(config.CACHE_DIR) if config is not None else os.environ.get("NUMBA_CACHE_DIR", "")


#: the directory numba caches compiled code in for this process (None: numba's default)
CACHE_DIR = configure(os.environ, _user_numba_cache_dir())
