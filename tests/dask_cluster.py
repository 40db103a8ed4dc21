"""A real Dask cluster for tests: a ``dask scheduler`` and ``dask worker`` processes on 127.0.0.1.

Each process is started in its own session (so its process group holds the nanny and the worker
it spawns) with the test process's environment, its ``PYTHONPATH`` led by the source tree the
tests import cyltrack from (so the workers run the same code and share the compiled cache:
``import cyltrack`` has set ``CYLTRACK_CACHE_DIR``). Every step has a timeout, and the groups are
killed in a ``finally``, whatever the test did. Without the ``dask`` command the test is skipped.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

import cyltrack

#: seconds for the scheduler to answer and the workers to join (a loaded 2-core machine)
START_TIMEOUT = 90.0
SRC = str(Path(cyltrack.__file__).resolve().parents[1])


def dask_command() -> str | None:
    """The ``dask`` command of this Python's environment, else the one on PATH."""
    beside = Path(sys.executable).with_name("dask")
    return str(beside) if beside.exists() else shutil.which("dask")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stop(proc: subprocess.Popen[bytes], sig: int = signal.SIGTERM, wait: float = 10.0) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, sig)
    try:
        proc.wait(wait)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(wait)


@dataclass
class Cluster:
    address: str
    scheduler: subprocess.Popen[bytes]
    workers: dict[str, subprocess.Popen[bytes]] = field(default_factory=dict)
    logs: Path = Path()

    def worker_address(self, name: str, client: Any) -> str:
        """The address of the worker started as ``name``."""
        for addr, info in client.scheduler_info(n_workers=-1)["workers"].items():
            if info["name"] == name:
                return str(addr)
        raise KeyError(name)

    def kill(self, proc: subprocess.Popen[bytes]) -> None:
        """SIGKILL a process group: the worker (or scheduler) dies without a goodbye."""
        _stop(proc, signal.SIGKILL)


@contextlib.contextmanager
def external_cluster(logs: Path, workers: int = 2,
                     worker_pythonpath: str | None = None) -> Iterator[Cluster]:
    """A scheduler and ``workers`` worker processes (one thread each), named w0, w1, …;
    ``worker_pythonpath`` replaces the source tree the workers import cyltrack from."""
    from distributed import Client

    dask = dask_command()
    if dask is None:
        pytest.skip("the `dask` command (distributed's CLI) is not installed")
    logs.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (SRC, os.environ.get("PYTHONPATH")) if p)
    wenv = dict(env)
    if worker_pythonpath is not None:
        wenv["PYTHONPATH"] = worker_pythonpath
    procs: list[subprocess.Popen[bytes]] = []

    def start(args: list[str], name: str, e: dict[str, str]) -> subprocess.Popen[bytes]:
        with open(logs / f"{name}.log", "wb") as log:
            p = subprocess.Popen([dask, *args], stdout=log, stderr=subprocess.STDOUT, env=e,
                                 start_new_session=True)
        procs.append(p)
        return p

    try:
        address = f"tcp://127.0.0.1:{free_port()}"
        port = address.rsplit(":", 1)[1]
        sched = start(["scheduler", "--host", "127.0.0.1", "--port", port, "--no-dashboard"],
                      "scheduler", env)
        cluster = Cluster(address, sched, logs=logs)
        for k in range(workers):
            cluster.workers[f"w{k}"] = start(
                ["worker", address, "--name", f"w{k}", "--nworkers", "1", "--nthreads", "1",
                 "--no-dashboard", "--death-timeout", "60"], f"w{k}", wenv)
        t0 = time.monotonic()
        with Client(address, timeout=f"{START_TIMEOUT}s", set_as_default=False) as client:
            client.wait_for_workers(workers, timeout=START_TIMEOUT - (time.monotonic() - t0))
        yield cluster
    finally:
        for p in reversed(procs):
            _stop(p)
