"""Running a sweep on Dask: one task per run, results streamed into runs.jsonl by the client.

:func:`run_sweep` is the one call for library users (``bench/missions.py``,
``vinerow compare``)::

    from vinerow.sweep import load_spec, run_sweep
    outcome = run_sweep(load_spec("spec.yaml"), "out/")              # a LocalCluster on this machine
    outcome = run_sweep(spec, "out/", scheduler="tcp://10.0.0.5:8786")  # an existing cluster
    outcome = run_sweep(spec, "out/", client=my_client, runner=my_fn)   # your Client, your per-run function

The steps are public too, so a command can check everything before it
connects anywhere: :func:`plan_sweep` (spec and output folder checked, runs
already in runs.jsonl skipped), :func:`connect` (LocalCluster or a scheduler's
address, with a connection timeout), :func:`execute` (submit, collect, record,
summarize).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import time
import uuid
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vinerow.checks import check_integer, check_positive
from vinerow.errors import ConfigError, InputError
from vinerow.io.jsonable import to_jsonable
from vinerow.sweep.spec import Run, SweepSpec, describe, expand, load_spec
from vinerow.sweep.store import RunStore, prepare_out_dir, read_records
from vinerow.sweep.summary import summarize, write_summary
from vinerow.sweep.task import Runner, error_text, run_task, simulate

CONNECT_TIMEOUT_S = 5.0
RecordCallback = Callable[[Mapping[str, Any]], None]


@dataclass(frozen=True)
class SweepPlan:
    """A checked sweep: every run, the ones still to do, and where the records go (``spec``: the first spec)."""

    spec: SweepSpec
    out_dir: Path
    runs: tuple[Run, ...]
    todo: tuple[Run, ...]


@dataclass(frozen=True)
class SweepOutcome:
    """What :func:`execute` did: runs in the spec, run now, skipped (recorded before), failed (of all recorded)."""

    runs: int
    ran: int
    skipped: int
    failed: int
    wall_s: float
    summary_json: Path | None  # None: execute(..., summary=False)
    summary_html: Path | None
    runs_file: Path

    def as_dict(self) -> dict[str, Any]:
        return {"runs": self.runs, "ran": self.ran, "skipped": self.skipped, "failed": self.failed,
                "wall_s": round(self.wall_s, 3), "summary": _text(self.summary_json),
                "summary_html": _text(self.summary_html), "runs_file": str(self.runs_file)}


def _text(path: Path | None) -> str | None:
    return None if path is None else str(path)


def plan_sweep(spec: SweepSpec | str | Path | Sequence[SweepSpec], out_dir: str | Path) -> SweepPlan:
    """Check the spec and the output folder (created), write ``spec.json``; the runs not yet in runs.jsonl.

    Several specs are one sweep (``bench/missions.py``: the missions, their
    reference and baseline runs, each with its own parameters): their runs in
    order, one runs.jsonl, one summary; ``spec.json`` lists them.  They must
    agree on ``retries``; a run two of them share runs once.
    """
    if isinstance(spec, (str, Path)):
        spec = load_spec(spec)
    specs = [spec] if isinstance(spec, SweepSpec) else list(spec)
    if not specs:
        raise InputError("the sweep has no spec")
    if len({s.retries for s in specs}) > 1:
        raise ConfigError(f"the specs of one sweep need the same retries, got {[s.retries for s in specs]}")
    out = prepare_out_dir(Path(out_dir))
    runs = tuple({r.id: r for s in specs for r in expand(s)}.values())
    if not runs:
        raise InputError("the sweep has no runs")
    done = {str(r["id"]) for r in read_records(out / "runs.jsonl")}
    described = describe(specs[0]) if len(specs) == 1 else {"specs": [describe(s) for s in specs]}
    (out / "spec.json").write_text(json.dumps(described, indent=1, allow_nan=False) + "\n")
    return SweepPlan(specs[0], out, runs, tuple(r for r in runs if r.id not in done))


def _cores() -> int:
    """The cores this process may run on (a Slurm or cgroup allocation), not the machine's."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def connect(scheduler: str | None = None, workers: int | None = None,
            timeout_s: float = CONNECT_TIMEOUT_S) -> Iterator[Any]:
    """A ``distributed.Client``: to ``scheduler`` (an address), or to a LocalCluster started here and stopped after.

    The LocalCluster has ``workers`` processes (default: the cores this process may use) of one
    thread each, listens on 127.0.0.1 only and has no dashboard.  An address
    that does not answer within ``timeout_s`` is an InputError (one line).
    """
    from distributed import Client, LocalCluster

    check_positive(timeout_s, "connect timeout")
    if scheduler is not None:
        if workers is not None:
            raise InputError("--workers starts a local cluster; it cannot be combined with --scheduler")
        try:
            client = Client(scheduler, timeout=timeout_s)  # type: ignore[no-untyped-call]
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"--scheduler {scheduler}: cannot reach a Dask scheduler within {timeout_s:g} s "
                             f"({error_text(exc)})") from None
        try:
            yield client
        finally:
            client.close()  # type: ignore[no-untyped-call]
        return
    n = check_integer(workers if workers is not None else _cores(), "--workers", minimum=1)
    with warnings.catch_warnings():
        # without a dashboard the scheduler still serves its health routes, on 127.0.0.1 like everything here;
        # when port 8787 is taken (another cluster on this machine) it picks a free one and says so: no news
        warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
        cluster = LocalCluster(  # type: ignore[no-untyped-call]
            n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, host="127.0.0.1",
            silence_logs=logging.ERROR)
    try:
        client = Client(cluster, timeout=timeout_s)  # type: ignore[no-untyped-call]
        try:
            yield client
        finally:
            client.close()  # type: ignore[no-untyped-call]
    finally:
        cluster.close()


def execute(plan: SweepPlan, client: Any | None, runner: Runner = simulate, retries: int | None = None,
            on_record: RecordCallback | None = None, summary: bool = True) -> SweepOutcome:
    """Submit the plan's runs (one task each), record each one as it finishes, then write the summary.

    Only this process writes runs.jsonl: one flushed line per finished run,
    never two for one id.  A task that raised an error other than a
    VinerowError is retried ``retries`` times by Dask (default: the spec's)
    and then recorded with its error; a task lost with its worker is rerun by
    the scheduler.  On Ctrl-C the runs in flight are cancelled (they run
    again next time), the summary of what is recorded is written and
    KeyboardInterrupt propagates.  With nothing left to run, ``client`` may be None.
    ``summary=False`` writes no summary files (``vinerow compare`` writes its own).
    """
    from distributed import as_completed

    tries = plan.spec.retries if retries is None else check_integer(retries, "retries", minimum=0)
    start = time.perf_counter()
    token = uuid.uuid4().hex[:8]  # a new key per call: a cluster never hands back an older sweep's result
    ran = 0
    with RunStore(plan.out_dir) as store:
        futures = {}
        try:
            for run in plan.todo:
                assert client is not None, "execute: runs to do need a client"
                fut = client.submit(run_task, runner, run.params, key=f"vinerow-run-{run.id}-{token}", retries=tries)
                futures[fut.key] = (fut, run)
            for fut in as_completed([f for f, _ in futures.values()]) if futures else ():  # type: ignore[no-untyped-call]
                _, run = futures.pop(fut.key)
                outcome = _outcome(fut)
                fut.release()
                if outcome is None:
                    continue
                record = store.append(run.id, run.params, outcome)
                if record is None:
                    continue
                ran += 1
                if on_record is not None:
                    on_record(record)
        finally:
            if futures and client is not None:
                client.cancel([f for f, _ in futures.values()])
            wall_s = time.perf_counter() - start
            counts = summarize(plan.runs, store.records, wall_s)
            json_path: Path | None = None
            html_path: Path | None = None
            if summary:
                json_path, html_path = write_summary(counts, plan.out_dir)
    return SweepOutcome(runs=len(plan.runs), ran=ran, skipped=len(plan.runs) - len(plan.todo), failed=counts["failed"],
                        wall_s=wall_s, summary_json=json_path, summary_html=html_path, runs_file=store.path)


def _outcome(fut: Any) -> dict[str, Any] | None:
    """A finished future's record fields (its error if it raised); None if it was cancelled (it runs next time)."""
    if fut.status == "finished":
        return dict(to_jsonable(fut.result()))
    if fut.status == "error":
        return {"status": "failed", "metrics": None, "wall_s": None, "error": error_text(fut.exception())}
    return None


def run_sweep(spec: SweepSpec | str | Path | Sequence[SweepSpec], out_dir: str | Path, client: Any = None,
              scheduler: str | None = None, workers: int | None = None, runner: Runner = simulate,
              on_record: RecordCallback | None = None, timeout_s: float = CONNECT_TIMEOUT_S,
              retries: int | None = None, summary: bool = True) -> SweepOutcome:
    """Plan, connect (unless ``client`` is given or nothing is left to run) and execute a sweep.

    See the module docstring; ``spec`` may be several specs (:func:`plan_sweep`),
    ``retries`` overrides the spec's, ``summary`` is :func:`execute`'s.
    """
    plan = plan_sweep(spec, out_dir)
    if client is not None or not plan.todo:
        return execute(plan, client, runner, retries=retries, on_record=on_record, summary=summary)
    with connect(scheduler, workers, timeout_s) as own:
        return execute(plan, own, runner, retries=retries, on_record=on_record, summary=summary)
