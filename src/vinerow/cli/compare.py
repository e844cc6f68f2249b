"""``vinerow compare``: run controllers on a suite of scenarios and print one table, write one plot."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from vinerow.cli._args import add_command
from vinerow.cli._common import (
    check_choice,
    check_out_dir,
    nonnegative_int,
    positive_float,
    print_json,
    warn_speed_above_limit,
)

DESCRIPTION = """\
Run each controller (with its filter) on each scenario of the suite, in closed loop in the
simulator, and compare the ground-truth lateral error to the canopy face (RMS, 95th percentile,
max), heading error, mode changes and collisions.  Prints one table and writes compare.png,
compare.csv and compare.json into --out."""

EPILOG = """\
examples:
  vinerow compare
  vinerow compare --runs thesis/thesis tracking/cv --scenarios straight curved gaps --seed 2 --out cmp
  vinerow compare --max-time 40 --json

controllers: thesis, tracking; filters: thesis, cv, none (a pair without /FILTER uses the thesis filter).
Every name and --out are checked before the first run.  --json prints ONE object {"rows": [...], "plot": path},
one row per scenario and pair with the lateral error RMS, p95 and max (m), heading error RMS (deg), mode
changes, collisions, end reason, times and filter errors.  Progress ("[k/n] running ...") goes to stderr.

exit status: 0 all runs done (collisions are reported in the table, not as a failure), 2 bad input,
130 interrupted (Ctrl-C writes the runs already done into --out first)."""

DEFAULT_RUNS = ("thesis/thesis", "tracking/cv")

ROW_KEYS = (
    "scenario", "controller", "filter", "lateral_error_rms_m", "lateral_error_p95_m",
    "lateral_error_max_m", "heading_error_rms_deg", "mode_changes", "collisions", "end_reason",
    "sim_time_s", "wall_time_s", "distance_m", "measured_distance_error_rms_m",
    "filtered_distance_error_rms_m", "filtered_heading_error_rms_deg", "filter_lag_s",
)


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
    p.add_argument("--json", action="store_true", help="print the rows as one JSON object")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from vinerow._runtime import compile_notice
    from vinerow.errors import ConfigError
    from vinerow.io.report import compare_table, write_compare
    from vinerow.pipeline import CONTROLLERS, FILTERS
    from vinerow.sim.scenarios import COMPARE_SUITE, get_scenario, run_scenario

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
    rows: list[dict[str, Any]] = []
    total = len(args.scenarios) * len(pairs)
    talk = not args.json or sys.stderr.isatty()  # stdout holds only the JSON; stderr progress for a person
    try:
        for name in args.scenarios:
            for controller, filt in pairs:
                if talk:
                    print(f"[{len(rows) + 1}/{total}] running {name} with {controller}/{filt} ...",
                          file=sys.stderr, flush=True)
                res = run_scenario(name, seed=args.seed, controller=controller, filter_name=filt,
                                   speed_mps=args.speed, max_time_s=args.max_time)
                rows.append({k: res.metrics.get(k) for k in ROW_KEYS})
    except KeyboardInterrupt:
        if rows:  # Ctrl-C keeps the runs already done
            write_compare(rows, args.out)
            print(f"vinerow compare: {len(rows)} of {total} runs done; partial results in {args.out}",
                  file=sys.stderr)
        raise
    paths = write_compare(rows, args.out)
    if args.json:
        print_json({"rows": rows, "plot": str(paths["plot"])})
    else:
        print(compare_table(rows))
        print(f"\nplot: {paths['plot'].resolve()}")
    return 0
