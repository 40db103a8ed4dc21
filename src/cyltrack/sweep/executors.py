"""Where a sweep's chunks run: in this process, in local worker processes, or on a Dask cluster.

Every executor maps one picklable function over chunk tasks and yields ``(task, result)`` as the
chunks finish, in whatever order; results do not depend on the executor because each rollout's
seed is fixed by its index (see :mod:`cyltrack.sweep.montecarlo`).

==========  =================================================================================
executor    how
==========  =================================================================================
local       the chunks one after another in this process; each chunk is a compiled batch
            (``simulate_batch``) that already uses every core through numba's ``prange``
processes   ``W`` local processes (``concurrent.futures.ProcessPoolExecutor``, *spawn* start
            method: numba's OpenMP layer is not fork-safe), each running whole chunks with
            ``cores // W`` numba threads so the machine is not oversubscribed
dask        chunks submitted to a ``dask.distributed`` scheduler (``Client(address)``, an
            external cluster or one handed over as ``client``); the address is checked for
            syntax before connecting, and the connection has a timeout
==========  =================================================================================

On Dask, before any work, :meth:`DaskExecutor.check_workers` asks every connected worker for its
cyltrack version and source key (the hash of the package's files, :mod:`cyltrack._cache`) and
whether each law of the run resolves there; a mismatch or a law that does not import is a
``ValueError`` naming the worker. Each task checks the same again on the worker that runs it
(workers may join later, e.g. from a batch queue) and sets that thread's numba threads to the
worker's ``--nthreads`` (numba's setting is per thread; its default is every core of the node,
which oversubscribes a node running several worker processes). A worker lost mid-run costs
nothing: the scheduler runs its chunks again elsewhere (Dask's ``allowed-failures``, 3 by
default, per chunk). When the scheduler itself goes away, or a chunk has killed that many
workers, :class:`ClusterLostError` is raised; the chunks already received are kept by the
caller.
"""

from __future__ import annotations

import contextlib
import functools
import ipaddress
import logging
import multiprocessing
import os
import re
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, TypeVar

T = TypeVar("T")
R = TypeVar("R")

#: Dask's transport protocols whose addresses are HOST:PORT
_HOST_PORT_PROTOCOLS = ("tcp", "tls", "ws", "wss", "ucx")
_LABEL = re.compile(r"^(?!-)[A-Za-z0-9-]{1,63}(?<!-)$")


class ClusterLostError(RuntimeError):
    """The Dask cluster stopped answering mid-run (the scheduler went away, or a chunk killed
    every worker it was given); what finished before is kept by the caller."""


class WorkerMismatchError(RuntimeError):
    """Raised on a worker whose cyltrack is not the one that planned the run."""


def check_scheduler_address(address: str) -> str:
    """Validate a Dask scheduler address without connecting; return it normalised.

    Accepted: ``PROTOCOL://HOST:PORT`` with PROTOCOL in tcp, tls, ws, wss, ucx, or ``HOST:PORT``
    (tcp assumed, as Dask does), or ``inproc://…``. HOST is an IPv4 address, a bracketed IPv6
    address, or a DNS name (RFC 1123 labels, the last not all digits); PORT is 1–65535.
    Raises ``ValueError`` naming ``scheduler`` and what is wrong.
    """
    if not isinstance(address, str) or not address.strip():
        raise ValueError(f"scheduler: expected an address like tcp://HOST:PORT, got {address!r}")
    addr = address.strip()
    if "://" in addr:
        proto, rest = addr.split("://", 1)
    else:
        proto, rest = "tcp", addr
    if proto == "inproc":
        if not rest:
            raise ValueError(f"scheduler: inproc address needs a path, got {address!r}")
        return addr
    if proto not in _HOST_PORT_PROTOCOLS:
        raise ValueError(f"scheduler: unknown protocol {proto!r} in {address!r}; expected one "
                         f"of {[*_HOST_PORT_PROTOCOLS, 'inproc']}")
    if rest.startswith("["):
        host, sep, port_s = rest[1:].partition("]:")
        if not sep:
            raise ValueError(f"scheduler: expected [IPv6]:PORT, got {address!r}")
        try:
            ipaddress.IPv6Address(host)
        except ValueError:
            raise ValueError(f"scheduler: {host!r} is not an IPv6 address "
                             f"(in {address!r})") from None
    else:
        host, sep, port_s = rest.rpartition(":")
        if not sep or not host:
            raise ValueError(f"scheduler: expected PROTOCOL://HOST:PORT (e.g. "
                             f"tcp://127.0.0.1:8786), got {address!r}")
        if re.fullmatch(r"[0-9.]+", host):
            try:
                ipaddress.IPv4Address(host)
            except ValueError:
                raise ValueError(f"scheduler: host {host!r} is not a valid IPv4 address "
                                 f"(each of 4 parts 0-255), in {address!r}") from None
        else:
            labels = host.rstrip(".").split(".")
            if (len(host) > 253 or not all(_LABEL.match(lab) for lab in labels)
                    or labels[-1].isdigit()):
                raise ValueError(f"scheduler: host {host!r} is not a valid host name, in "
                                 f"{address!r}")
    if not port_s.isdigit() or not 1 <= int(port_s) <= 65535:
        raise ValueError(f"scheduler: port must be an integer in 1..65535, got {port_s!r} in "
                         f"{address!r}")
    return f"{proto}://{rest}"


class LocalExecutor:
    """The chunks one after another in this process."""

    name = "local"

    def map(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[tuple[T, R]]:
        for task in tasks:
            yield task, fn(task)

    def check_workers(self, laws: Sequence[str]) -> None:
        """Nothing to check: the tasks run in this process."""

    def close(self) -> None:
        pass


def _init_worker(threads: int) -> None:
    import numba

    numba.set_num_threads(threads)


class ProcessExecutor:
    """``workers`` local processes (spawn), each with ``cores // workers`` numba threads."""

    name = "processes"

    def __init__(self, workers: int) -> None:
        self.workers = workers
        threads = max(1, (os.cpu_count() or 1) // workers)
        self._pool = ProcessPoolExecutor(max_workers=workers,
                                         mp_context=multiprocessing.get_context("spawn"),
                                         initializer=_init_worker, initargs=(threads,))

    def map(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[tuple[T, R]]:
        futures = {self._pool.submit(fn, t): t for t in tasks}
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        finally:
            for fut in futures:
                fut.cancel()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

    def check_workers(self, laws: Sequence[str]) -> None:
        """Nothing to check: the workers are this Python on this machine, and a law that does
        not import there fails its first chunk with its own error."""


@functools.lru_cache(maxsize=1)
def identity() -> tuple[str, str]:
    """(cyltrack's version, its source key) in this process: what every worker must match."""
    import cyltrack
    from cyltrack import _cache

    return cyltrack.__version__, _cache.source_key(os.path.dirname(_cache.__file__),
                                                   cyltrack.__version__)


def worker_report(laws: Sequence[str]) -> dict[str, Any]:
    """Run on a worker (``client.run``): its identity, Python and, per law name, why it does
    not resolve there (None: it does)."""
    import sys

    from cyltrack import control

    errors: dict[str, str | None] = {}
    for law in laws:
        try:
            control.resolve(law)
            errors[law] = None
        except Exception as exc:  # report any failure: the plugin is the user's code
            errors[law] = f"{type(exc).__name__}: {exc}"
    version, key = identity()
    return {"version": version, "key": key, "python": sys.version.split()[0], "laws": errors}


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def _describe(version: str, key: str) -> str:
    return f"cyltrack {version} (source key {key})"


def on_worker(fn: Callable[[T], R], task: T, expected: tuple[str, str]) -> R:
    """``fn(task)`` on a Dask worker: refuse to run with another cyltrack than ``expected``,
    and use as many numba threads as the worker has task threads."""
    from distributed import get_worker

    here = identity()
    if here != expected:
        raise WorkerMismatchError(f"worker {get_worker().address} has {_describe(*here)}, the run "
                             f"was planned with {_describe(*expected)}: install the same "
                             f"cyltrack on every worker")
    import numba

    # per thread in numba; a sweep's chunks take a lock around the batch, so one chunk at a
    # time uses the worker's --nthreads cores
    most = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]
    numba.set_num_threads(max(1, min(get_worker().state.nthreads, most)))
    return fn(task)


class DaskExecutor:
    """Chunks on a ``dask.distributed`` cluster: an existing ``client``, or one connected to
    ``address`` with ``timeout`` seconds to connect (and, later, to reconnect)."""

    name = "dask"

    def __init__(self, address: str | None = None, *, client: Any = None,
                 timeout: float = 5.0) -> None:
        from distributed import Client

        self._own = client is None
        if client is None:
            try:
                client = Client(address, timeout=f"{timeout}s", set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise ValueError(f"scheduler: could not connect to {address!r} within "
                                 f"{timeout} s ({type(exc).__name__}: {exc})") from None
        self.client = client
        self.address = client.scheduler.address if address is None else address
        self._lost = False

    def check_workers(self, laws: Sequence[str]) -> None:
        """Every connected worker has this cyltrack and resolves every law in ``laws``;
        ``ValueError`` naming the worker otherwise. (Workers that join later are checked by
        each task.)"""
        expected = identity()
        reports = self.client.run(worker_report, list(laws))
        for worker, r in sorted(reports.items()):
            if (r["version"], r["key"]) != expected:
                raise ValueError(f"scheduler: worker {worker} has "
                                 f"{_describe(r['version'], r['key'])}, this process "
                                 f"{_describe(*expected)}: install the same cyltrack on every "
                                 f"worker")
            for law, err in r["laws"].items():
                if err is not None:
                    raise ValueError(f"controllers: {law!r} does not resolve on worker "
                                     f"{worker} ({err}); install the module on every worker "
                                     f"(or add its directory to their PYTHONPATH) and restart "
                                     f"them")

    def map(self, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[tuple[T, R]]:
        from concurrent.futures import CancelledError

        from distributed import KilledWorker
        from distributed import as_completed as dask_as_completed

        expected = identity()
        futures = {}
        for t in tasks:
            fut = self.client.submit(on_worker, fn, t, expected, pure=False)
            futures[fut.key] = (fut, t)
        try:
            # the client's own loop: without it as_completed looks for a default client, and
            # one made with set_as_default=False (an external scheduler) is not one
            for fut in dask_as_completed([f for f, _ in futures.values()],
                                         loop=self.client.loop):
                try:
                    res = fut.result()
                except CancelledError:
                    self._lost = True
                    raise ClusterLostError(f"the connection to the Dask scheduler "
                                           f"{self.address} was lost") from None
                except KilledWorker as exc:
                    raise ClusterLostError(f"a task killed every worker it ran on "
                                           f"({_one_line(exc)})") from None
                except WorkerMismatchError as exc:
                    raise ValueError(f"scheduler: {exc}") from None
                # drop the future: the worker may free the result
                yield futures.pop(fut.key)[1], res
        finally:
            for f, _ in futures.values():
                with contextlib.suppress(Exception):  # the client may be closed already
                    f.cancel()

    def close(self) -> None:
        if not self._own:
            return
        log = logging.getLogger("distributed.client")
        level = log.level
        if self._lost:
            # closing stops the client's attempts to reconnect, which it logs as tracebacks;
            # the caller has already said what happened
            log.setLevel(logging.CRITICAL)
        try:
            with contextlib.suppress(Exception):  # a lost scheduler: nothing left to close
                self.client.close(timeout=2)
        finally:
            log.setLevel(level)


Executor = LocalExecutor | ProcessExecutor | DaskExecutor
