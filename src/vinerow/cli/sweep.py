"""``vinerow sweep``: a grid or random draw of simulator runs on Dask, resumable; runs.jsonl and a summary."""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path
from typing import Any

from vinerow.cli._common import (
    existing_file,
    nonnegative_int,
    positive_float,
    positive_int,
    print_json,
    progress_bar,
)

DESCRIPTION = """\
Run every combination (mode: grid) or a random draw (mode: random) of scenarios, world files or
world families (block.*), seeds, controllers, filters, speeds and config fields (dotted names:
camera.*, loop.*, pipeline.*, world.*) of SPEC.yaml, one Dask task per run.  Each finished run is
one line of DIR/runs.jsonl (its parameters, metrics, wall time, or its error); DIR/summary.json
and DIR/summary.html give per-metric tables (median, 95 % interval, worst case over the seeds)
and plots.  Rerunning with the same DIR skips the runs already recorded.  By default a local Dask
cluster (one process per core, 127.0.0.1 only, no dashboard) runs the tasks; --scheduler uses an
existing cluster (docs/sweep.md: Slurm with dask-jobqueue)."""

EPILOG = """\
examples:
  vinerow sweep spec.yaml --out sweep-out
  vinerow sweep spec.yaml --out sweep-out --workers 4
  vinerow sweep spec.yaml --out sweep-out --scheduler tcp://10.1.2.3:8786 --json

The spec format is in docs/sweep.md.  The spec, every config field and value, the world files and
--out are checked before any run starts; --scheduler must answer within --connect-timeout.
--json prints ONE object {"runs", "ran", "skipped", "failed", "wall_s", "summary", "summary_html",
"runs_file"}.  A progress bar with ETA goes to stderr.

exit status: 0 every run succeeded, 1 some runs failed (each is recorded with its error, the others
ran; the summary groups the errors), 2 bad input (spec, --out, unreachable scheduler), 130
interrupted (the runs already finished stay in runs.jsonl; the next call goes on from there)."""


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="run a grid or random draw of simulations on Dask (local or a cluster), resumable",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("spec", type=existing_file, metavar="SPEC.yaml", help="the sweep spec (YAML, docs/sweep.md)")
    p.add_argument("--out", type=Path, default=Path("vinerow-sweep"), metavar="DIR",
                   help="output folder: runs.jsonl, summary.json, summary.html (default ./vinerow-sweep/)")
    p.add_argument("--workers", type=positive_int, default=None, metavar="N",
                   help="worker processes of the local cluster, one thread each (default: the core count)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="use this running Dask scheduler instead of a local cluster")
    p.add_argument("--connect-timeout", type=positive_float, default=5.0, metavar="S",
                   help="give up on --scheduler after this many seconds (default 5)")
    p.add_argument("--retries", type=nonnegative_int, default=None, metavar="N",
                   help="Dask retries of a task that raised an unexpected error (default: the spec's, 2)")
    p.add_argument("--json", action="store_true", help="print one JSON object with the counts and the paths")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from vinerow.errors import ConfigError
    from vinerow.sweep import connect, execute, plan_sweep

    if args.workers is not None and args.scheduler is not None:
        raise ConfigError("--workers starts a local cluster; it cannot be combined with --scheduler")
    plan = plan_sweep(args.spec, args.out)  # everything checked before any connection or run
    talk = not args.json or sys.stderr.isatty()
    skipped = len(plan.runs) - len(plan.todo)
    if talk and skipped:
        print(f"vinerow sweep: {skipped} of {len(plan.runs)} runs already in {plan.out_dir / 'runs.jsonl'}",
              file=sys.stderr)
    # nothing left to run: no cluster is started, the summary is written again
    cluster = connect(args.scheduler, args.workers, args.connect_timeout) if plan.todo else contextlib.nullcontext()
    with cluster as client:
        bar = progress_bar(total=len(plan.todo), desc="sweep", unit="run", enabled=talk)
        failed = 0

        def on_record(record: Any) -> None:
            nonlocal failed
            failed += record["status"] != "ok"
            bar.update(1)
            if failed:
                bar.set_postfix(failed=failed, refresh=False)

        try:
            outcome = execute(plan, client, retries=args.retries, on_record=on_record)
        finally:
            bar.close()
    if args.json:
        print_json(outcome.as_dict())
    else:
        print(f"{outcome.ran} runs done ({outcome.skipped} already recorded), {outcome.failed} failed, "
              f"{outcome.wall_s:.1f} s")
        print(f"runs: {outcome.runs_file}\nsummary: {outcome.summary_html}")
    return 1 if outcome.failed else 0
