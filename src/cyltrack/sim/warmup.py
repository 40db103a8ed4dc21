"""A second process that compiles, into the shared disk cache, what a run needs later.

numba compiles a function on one core, and a cold ``cyltrack reproduce`` spends most of its time
compiling: the single-rollout engine, the batch engine (each ``_run`` with every check and the
RK4 inlined, over two minutes apiece on a 2-vCPU AMD EPYC), then each law. :func:`start` launches
``python -c 'from cyltrack.sim.warmup import main; main()'`` with a list of *items* (``"one"``:
:data:`~cyltrack.sim.engine.rollout_one`; ``"batch"``: :data:`~cyltrack.sim.engine.batch_rollouts`
and the group engine it calls; ``"law:<name>"``: one of cyltrack's own laws), and the run goes on.
It inherits this process's environment, so it writes into the same keyed cache directory
(:mod:`cyltrack._cache`).

Each item is compiled by one process only. Before compiling an item, either process *claims*
it by creating ``<item>.claim`` exclusively in a directory the two share: the helper skips what
the run has claimed, and the run, reaching an item the helper holds, waits for its
``<item>.done`` (or for the helper to exit) and then loads it from the cache. So no work is done
twice, and no function is saved to the cache by both processes at once: numba's index of a
function's signatures is read, extended and rewritten without a lock, and two processes saving
two signatures of one function together can leave the index naming the other's data file.
Functions that several items compile for different types are why :data:`GROUPS` exists.

The helper never prints, its failures only mean the run compiles the item itself (it marks an
item done even when compiling it failed), and :meth:`Warmup.stop` ends it when the run ends.
``CYLTRACK_WARMUP=off`` disables it. Under ``NUMBA_DISABLE_JIT=1`` there is nothing to compile.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from typing import Any

#: items that share a cached function compiled for different argument types (ASMC-NN's and
#: the printed ASMC-NN's networks call ``rbf.network_lanes`` with different tuples): claiming
#: one claims the group, so one process compiles all of them
GROUPS = {"law:asmc-nn-paper": "law:asmc-nn"}

#: how long the run waits for an item the helper holds before compiling it itself, s (a
#: compile takes minutes at most; this only bounds a helper that hangs)
WAIT_LIMIT = 900.0
POLL = 0.05

#: the warm-up this process started (:func:`start`), which :func:`wait` consults
_active: Warmup | None = None


def law_item(name: str) -> str:
    return "law:" + name


def _key(item: str) -> str:
    """The name under which ``item`` is claimed and marked done: its group's (:data:`GROUPS`)."""
    return GROUPS.get(item, item).replace(":", "_")


def _dispatchers(item: str) -> list[Any]:
    """The numba dispatchers ``item`` compiles (empty: an unknown item)."""
    from cyltrack.sim import engine

    if item == "one":
        return [engine.rollout_one]
    if item == "batch":
        return [engine.batch_rollouts, engine.rollout_group]
    if item.startswith("law:"):
        from cyltrack import control

        try:
            cls = control.resolve(item[4:])
        except ValueError:
            return []
        # the raw dispatcher: reading ``cls.law`` would compile it
        law = next((vars(k)["law"] for k in cls.__mro__ if "law" in vars(k)), None)
        raw = getattr(law, "law", None)
        return [raw] if raw is not None else []
    return []


def cached(item: str) -> bool:
    """Whether every dispatcher of ``item`` has a current entry in the disk cache (a read of
    its index file; nothing is compiled or loaded). False when unsure."""
    from numba.core.dispatcher import Dispatcher

    disps = _dispatchers(item)
    if not disps:
        return False
    for d in disps:
        if not isinstance(d, Dispatcher):  # NUMBA_DISABLE_JIT: plain Python, nothing to compile
            continue
        try:
            index = d._cache._cache_file  # type: ignore[attr-defined]
            if not index._load_index():
                return False
        except Exception:  # numba's cache internals changed, or an unreadable index
            return False
    return True


def compile_item(item: str) -> None:
    """Compile ``item`` (or load it from the disk cache) in this process."""
    from cyltrack.sim import engine

    if item == "one":
        engine.compiled(engine.rollout_one)
    elif item == "batch":
        engine.compiled(engine.batch_rollouts)
    elif item.startswith("law:"):
        from cyltrack import control

        control.resolve(item[4:]).law  # noqa: B018 - reading it compiles it
    else:
        raise ValueError(f"item: unknown warm-up item {item!r}")


def _claim(directory: str, key: str) -> bool:
    try:
        os.close(os.open(os.path.join(directory, key + ".claim"),
                         os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return False
    return True


def _done_path(directory: str, key: str) -> str:
    return os.path.join(directory, key + ".done")


def _mark_done(directory: str, key: str) -> None:
    with contextlib.suppress(OSError), open(_done_path(directory, key), "w"):
        pass


class Warmup:
    """A running helper (:func:`start`) and the directory of its claims."""

    def __init__(self, proc: subprocess.Popen[bytes], directory: str) -> None:
        self.proc = proc
        self.directory = directory
        self.owned: set[str] = set()

    def wait(self, item: str) -> None:
        """Before this process compiles ``item``: claim it (its group), or wait until the
        helper that holds it is done with it (or has exited)."""
        key = _key(item)
        if key in self.owned:
            return
        if _claim(self.directory, key):
            self.owned.add(key)  # ours now: the helper skips it
            return
        deadline = time.monotonic() + WAIT_LIMIT
        done = _done_path(self.directory, key)
        while (not os.path.exists(done) and self.proc.poll() is None
               and time.monotonic() < deadline):
            time.sleep(POLL)

    def stop(self) -> None:
        """End the helper if it still runs, and remove the claims."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        shutil.rmtree(self.directory, ignore_errors=True)


def start(items: Sequence[str]) -> Warmup | None:
    """Start a helper compiling ``items`` in that order (those not in the disk cache already);
    None when nothing is left to compile, when ``CYLTRACK_WARMUP=off``, or when it could not
    be started. The started helper becomes the one :func:`wait` consults."""
    global _active
    if os.environ.get("CYLTRACK_WARMUP", "").lower() in ("off", "0", "no", "false"):
        return None
    try:
        todo = [i for i in dict.fromkeys(items) if not cached(i)]
    except Exception:  # never fail the run for its warm-up
        return None
    if not todo:
        return None
    directory = None
    try:
        directory = tempfile.mkdtemp(prefix="cyltrack-warmup-")
        proc = subprocess.Popen(
            [sys.executable, "-c", "from cyltrack.sim.warmup import main; main()", directory,
             *todo],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except Exception:
        if directory is not None:
            shutil.rmtree(directory, ignore_errors=True)
        return None
    _active = Warmup(proc, directory)
    return _active


def stop() -> None:
    """End the warm-up :func:`start` started, if any."""
    global _active
    if _active is not None:
        _active.stop()
        _active = None


def wait(item: str) -> None:
    """Before compiling ``item``: a no-op unless a warm-up runs (:meth:`Warmup.wait`)."""
    if _active is not None:
        _active.wait(item)


def run_items(directory: str, items: Sequence[str]) -> None:
    """The helper's loop: each group of ``items`` (:data:`GROUPS`, in the order of its first
    item) not claimed yet is claimed, its items compiled, and it is marked done."""
    groups: dict[str, list[str]] = {}
    for item in items:
        groups.setdefault(_key(item), []).append(item)
    for key, members in groups.items():
        if not _claim(directory, key):
            continue
        try:
            for item in members:
                compile_item(item)
        except Exception:  # the run compiles what is left itself
            pass
        finally:
            _mark_done(directory, key)


def main() -> None:
    """Entry point of the helper process: ``<claims directory> <item> ...``."""
    run_items(sys.argv[1], sys.argv[2:])
