"""Dask fixtures for the sweep tests: a 2-worker LocalCluster and a separate scheduler + workers, all on 127.0.0.1.

Every process started here is stopped when its fixture ends (``finally``);
the workers find ``vinerow`` and ``sweep_stubs`` through PYTHONPATH.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

HERE = Path(__file__).resolve().parent
SRC = HERE.parents[1] / "src"
DASK = Path(sys.executable).parent / "dask"


def worker_pythonpath() -> str:
    parts = [str(SRC), str(HERE)]
    if os.environ.get("PYTHONPATH"):
        parts.append(os.environ["PYTHONPATH"])
    return os.pathsep.join(parts)


@pytest.fixture(scope="module")
def local_client() -> Iterator[Any]:
    """A client of a LocalCluster with 2 worker processes (spawned: they inherit PYTHONPATH)."""
    from vinerow.sweep import connect

    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = worker_pythonpath()
    try:
        with connect(workers=2, timeout_s=60.0) as client:
            client.wait_for_workers(2, timeout=120)
            yield client
    finally:
        if old is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = old


@dataclass
class DaskPair:
    address: str
    scheduler: subprocess.Popen[bytes]
    workers: list[subprocess.Popen[bytes]]


def _stop(proc: subprocess.Popen[bytes]) -> None:
    """SIGTERM to the process group (a `dask worker` is a nanny plus its worker process), SIGKILL if it lingers."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=10)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            pass
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)  # the group may outlive its leader
    proc.wait(timeout=10)


@pytest.fixture
def dask_pair(tmp_path: Path) -> Iterator[DaskPair]:
    """`dask scheduler` and two `dask worker` subprocesses on 127.0.0.1, each in its own process group."""
    env = {**os.environ, "PYTHONPATH": worker_pythonpath()}
    sched_file = tmp_path / "scheduler.json"
    procs: list[subprocess.Popen[bytes]] = []
    try:
        scheduler = subprocess.Popen(
            [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0", "--scheduler-file", str(sched_file),
             "--no-dashboard"], env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        procs.append(scheduler)
        deadline = time.monotonic() + 60
        while not sched_file.exists() or not sched_file.read_text().strip():
            assert scheduler.poll() is None, "dask scheduler exited"
            assert time.monotonic() < deadline, "dask scheduler did not write its scheduler file"
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        workers = []
        for _ in range(2):
            w = subprocess.Popen([str(DASK), "worker", "--scheduler-file", str(sched_file), "--nthreads", "1",
                                  "--no-dashboard"], env=env, start_new_session=True,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            procs.append(w)
            workers.append(w)
        yield DaskPair(address, scheduler, workers)
    finally:
        for p in reversed(procs):
            _stop(p)
