"""``vinerow compare``: run controllers on a suite of scenarios and print one table, write one plot.

The runs are a small built-in sweep (``vinerow.sweep``: one Dask task per
scenario and controller/filter pair on a LocalCluster of ``--workers``
processes), so they run in parallel; the table keeps the order of the
scenarios and pairs as given.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from vinerow.cli._args import add_command
from vinerow.cli._common import (
    check_choice,
    check_out_dir,
    nonnegative_int,
    positive_float,
    positive_int,
    print_json,
    warn_speed_above_limit,
)

DESCRIPTION = """\
Run each controller (with its filter) on each scenario of the suite, in closed loop in the
simulator, and compare the ground-truth lateral error to the canopy face (RMS, 95th percentile,
max), heading error, mode changes and collisions.  Prints one table and writes compare.png,
compare.csv and compare.json into --out.  The runs are a small built-in sweep (docs/sweep.md):
one task per scenario and pair on a local Dask cluster of --workers processes."""

EPILOG = """\
examples:
  vinerow compare
  vinerow compare --runs thesis/thesis tracking/cv --scenarios straight curved gaps --seed 2 --out cmp
  vinerow compare --max-time 40 --json
  vinerow compare --workers 1

controllers: thesis, tracking; filters: thesis, cv, none (a pair without /FILTER uses the thesis filter).
Every name and --out are checked before the first run.  --json prints ONE object {"rows": [...], "plot": path},
one row per scenario and pair with the lateral error RMS, p95 and max (m), heading error RMS (deg), mode
changes, collisions, end reason, times and filter errors.  Progress ("[k/n] SCENARIO with
CONTROLLER/FILTER: END REASON", one line per finished run) goes to stderr.

exit status: 0 all runs done (collisions are reported in the table, not as a failure), 2 bad input or
a run that raised (the other runs are written into --out first), 130 interrupted (Ctrl-C writes the
runs already done into --out first)."""

DEFAULT_RUNS = ("thesis/thesis", "tracking/cv")

ROW_KEYS = (
    "scenario", "controller", "filter", "lateral_error_rms_m", "lateral_error_p95_m",
    "lateral_error_max_m", "heading_error_rms_deg", "mode_changes", "collisions", "end_reason",
    "sim_time_s", "wall_time_s", "distance_m", "measured_distance_error_rms_m",
    "filtered_distance_error_rms_m", "filtered_heading_error_rms_deg", "filter_lag_s",
)
NOT_FLOAT = frozenset({"scenario", "controller", "filter", "mode_changes", "collisions", "end_reason"})


def register(subparsers: Any) -> None:
    summary = "compare controllers and filters on a suite of simulated scenarios"
    p = add_command(subparsers, "compare", summary, DESCRIPTION, EPILOG)
    p.add_argument("--runs", nargs="+", default=list(DEFAULT_RUNS), metavar="CONTROLLER/FILTER",
                   help=f"controller/filter pairs (default: {' '.join(DEFAULT_RUNS)})")
    p.add_argument("--scenarios", nargs="+", default=None, metavar="NAME",
                   help="scenarios (default: the compare suite, vinerow.sim.scenarios.COMPARE_SUITE: straight "
                        "curved gaps noisy dropouts)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="seed (default 0)")
    p.add_argument("--speed", type=positive_float, default=None, metavar="M_PER_S",
                   help="forward speed of every controller (default: each controller's)")
    p.add_argument("--max-time", type=positive_float, default=None, metavar="S",
                   help="simulated time limit of each run (default: each scenario's)")
    p.add_argument("--out", type=Path, default=Path("vinerow-compare"), metavar="DIR",
                   help="output folder (default ./vinerow-compare/)")
    p.add_argument("--workers", type=positive_int, default=None, metavar="N",
                   help="worker processes of the local Dask cluster, one thread each (default: the core count, "
                        "as vinerow sweep)")
    p.add_argument("--json", action="store_true", help="print the rows as one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from vinerow._runtime import compile_notice
    from vinerow.errors import ConfigError
    from vinerow.io.report import compare_table, write_compare
    from vinerow.pipeline import CONTROLLERS, FILTERS
    from vinerow.sim.scenarios import COMPARE_SUITE, get_scenario

    if args.scenarios is None:
        args.scenarios = list(COMPARE_SUITE)
    # Every name and --out are checked before the first run: a typo in the last pair costs nothing.
    pairs = []
    for text in args.runs:
        controller, _, filt = text.partition("/")
        check_choice(controller, CONTROLLERS.names(needs_map=False), "controller", f"--runs {text}")
        check_choice(filt or "thesis", FILTERS.names(), "filter", f"--runs {text}")
        pairs.append((controller, filt or "thesis"))
    for name in args.scenarios:
        get_scenario(name)
        if get_scenario(name).mission:
            raise ConfigError(f"compare runs single-row scenarios; {name!r} is a whole-block mission")
    check_out_dir(args.out)
    compile_notice("compare")
    warn_speed_above_limit("compare", args.speed)
    talk = not args.json or sys.stderr.isatty()  # stdout holds only the JSON; stderr progress for a person
    rows = run_suite(args.scenarios, pairs, args.seed, args.speed, args.max_time, args.out, args.workers, talk)
    paths = write_compare(rows, args.out)
    if args.json:
        print_json({"rows": rows, "plot": str(paths["plot"])})
    else:
        print(compare_table(rows))
        print(f"\nplot: {paths['plot'].resolve()}")
    return 0


def suite_params(scenarios: Sequence[str], pairs: Sequence[tuple[str, str]], seed: int, speed_mps: float | None,
                 max_time_s: float | None) -> list[dict[str, Any]]:
    """The sweep parameters of every run in table order (scenario, then pair), as ``vinerow.sweep.simulate`` takes."""
    fixed = {k: v for k, v in (("speed_mps", speed_mps), ("max_time_s", max_time_s)) if v is not None}
    return [{"scenario": name, "controller": c, "filter": f, **fixed, "seed": seed}
            for name in scenarios for c, f in pairs]


def _row(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """A table row from a run's recorded metrics; NaN, which the record stores as null, back as NaN."""
    row = {k: metrics.get(k) for k in ROW_KEYS}
    return {k: (math.nan if v is None and k not in NOT_FLOAT else v) for k, v in row.items()}


def run_suite(scenarios: Sequence[str], pairs: Sequence[tuple[str, str]], seed: int, speed_mps: float | None,
              max_time_s: float | None, out: Path, workers: int | None, talk: bool) -> list[dict[str, Any]]:
    """Run the suite as one sweep (records in a temporary folder); the rows in table order.

    A run that raised: the other rows are written into ``out`` and the first
    error is a SimulationError.  Ctrl-C: the rows done are written into
    ``out`` and KeyboardInterrupt propagates.
    """
    from vinerow.errors import SimulationError
    from vinerow.io.report import write_compare
    from vinerow.sweep import parse_spec, run_id, run_sweep

    order = suite_params(scenarios, pairs, seed, speed_mps, max_time_s)
    fixed = {k: v for k, v in order[0].items() if k not in ("scenario", "controller", "filter", "seed")}
    spec = parse_spec({"seeds": [seed], "parameters": {
        "scenario": list(dict.fromkeys(scenarios)), "controller+filter": [list(p) for p in dict.fromkeys(pairs)],
        **fixed}})
    done: dict[str, dict[str, Any]] = {}
    failed: dict[str, str] = {}

    def on_record(record: Mapping[str, Any]) -> None:
        p = record["params"]
        what = f"{p['scenario']} with {p['controller']}/{p['filter']}"
        if record["status"] == "ok":
            done[str(record["id"])] = _row(record["metrics"])
        else:
            failed[str(record["id"])] = f"{what}: {record['error']}"
        if talk:
            end = record["error"] if record["status"] != "ok" else record["metrics"].get("end_reason")
            print(f"[{len(done) + len(failed)}/{len(order)}] {what}: {end}", file=sys.stderr, flush=True)

    def rows() -> list[dict[str, Any]]:
        ids = [run_id(p) for p in order]
        return [done[i] for i in ids if i in done]

    try:
        with tempfile.TemporaryDirectory(prefix="vinerow-compare-") as tmp:
            run_sweep(spec, tmp, workers=workers, on_record=on_record, summary=False)
    except KeyboardInterrupt:
        if done:  # Ctrl-C keeps the runs already done
            write_compare(rows(), out)
            print(f"vinerow compare: {len(rows())} of {len(order)} runs done; partial results in {out}",
                  file=sys.stderr)
        raise
    if failed:
        if done:
            write_compare(rows(), out)
        raise SimulationError(f"{len(failed)} of {len(order)} runs failed (the others are in {out}); "
                              f"{next(iter(failed.values()))}")
    return rows()
