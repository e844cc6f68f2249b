"""Faults in the field: every fault of vinerow.sim.faults on several seeds, and a table of what the robot did.

    PYTHONPATH=src .venv/bin/python bench/faults.py                       # every fault, seeds 0 1, 2 workers
    PYTHONPATH=src .venv/bin/python bench/faults.py --seeds 0 --faults camera_stop:2.5 --json out.jsonl

Each run is the default scenario (tracking/cv, row 0's left face at 0.6 m) with one fault injected 2.5 s in
and a short ``--max-time`` (9 s); the mode-change fault runs the thesis chain (whose goCloser /
goFurther change to side mode; tracking/cv never changes mode).  Per fault the table gives, over the
seeds: how long and how far (m driven, ground truth) after its start the robot's side detected it and by
which cause, the outcomes (``safe_stop``: detected and at rest at the end of the run), the distance from
the robot's footprint to the nearest canopy where it came to rest, and the largest time it moved while its
wheels were changing mode (must be 0).  A collision or an undetected fault makes the exit status 1.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from typing import Any

# fault, controller/filter ("-": the scenario's), max time (s)
RUNS: tuple[tuple[str, str, float], ...] = (
    ("none:0", "-", 9.0),
    ("camera_stop:2.5", "-", 9.0),
    ("camera_freeze:2.5", "-", 9.0),
    ("camera_late:2.5:0.5", "-", 9.0),
    ("camera_burst:2.5:1", "-", 9.0),
    ("encoder_stuck@FL:2.5", "-", 9.0),
    ("encoder_backwards@RR:2.5", "-", 9.0),
    ("drive_fail@FL:2.5:0.3", "-", 9.0),
    ("drive_slip@FR:2.5:0.5", "-", 9.0),
    ("mode_stuck:0", "thesis", 25.0),
    ("gamepad_unplugged:2.5", "-", 9.0),
    ("clock_jump:2.5:10", "-", 9.0),
    ("clock_jump:2.5:-10", "-", 9.0),
)

def run_one(job: tuple[str, str, float, int]) -> dict[str, Any]:
    """One run: the fault's entry of ``metrics["faults"]`` with the run's end reason and collisions."""
    from dataclasses import replace

    from vinerow.sim.faults import parse_fault
    from vinerow.sim.scenarios import get_scenario, run_scenario
    from vinerow.sim.world import World

    text, chain, max_time_s, seed = job
    spec = get_scenario("default").world(seed)
    world = World.from_spec(replace(spec, faults=(parse_fault(text),)))
    controller = filter_name = None if chain == "-" else chain
    started = time.perf_counter()
    result = run_scenario("default", seed, controller=controller, filter_name=filter_name, world=world,
                          max_time_s=max_time_s)
    entry = dict(result.metrics["faults"][0])
    entry.update({"seed": seed, "chain": chain, "end_reason": result.end_reason,
                  "collisions": result.metrics["collisions"], "sim_time_s": result.metrics["sim_time_s"],
                  "wall_s": round(time.perf_counter() - started, 1), "request": text})
    return entry


def _span(values: list[float | None], digits: int = 2) -> str:
    got = [v for v in values if v is not None]
    if not got:
        return "-"
    lo, hi = min(got), max(got)
    return f"{lo:.{digits}f}" if lo == hi else f"{lo:.{digits}f}-{hi:.{digits}f}"


def table(entries: list[dict[str, Any]]) -> str:
    """The Markdown table of docs/reliability.md: one line per fault over its seeds."""
    head = ("| fault | chain | seeds | detected by | detected after (s) | after (m) | outcome | "
            "canopy at the stop (m) | moved in a mode change (s) |\n|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for text, chain, _ in RUNS:
        rows = [e for e in entries if e["request"] == text]
        if not rows:
            continue
        causes = sorted({str(e["cause"]) for e in rows if e["cause"]}) or ["-"]
        outcomes = Counter(e["outcome"] for e in rows)
        outcome = ", ".join(f"{n}/{len(rows)} {k}" for k, n in sorted(outcomes.items()))
        lines.append(
            f"| `{rows[0]['fault']}` | {'tracking/cv' if chain == '-' else chain + '/' + chain} | {len(rows)} | "
            f"{', '.join(causes)} | {_span([e['detected_after_s'] for e in rows])} | "
            f"{_span([e['detected_after_m'] for e in rows])} | {outcome} | "
            f"{_span([e['canopy_distance_m'] for e in rows])} | "
            f"{max(float(e['mode_change_motion_s']) for e in rows):g} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--faults", nargs="+", default=None, metavar="FAULT",
                        help="only these (as written in RUNS, e.g. camera_stop:3)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", default=None, metavar="FILE",
                        help="also write every run's entry here, one JSON line each as it finishes")
    args = parser.parse_args(argv)
    runs = [r for r in RUNS if args.faults is None or r[0] in args.faults]
    jobs = [(text, chain, max_time_s, seed) for text, chain, max_time_s in runs for seed in args.seeds]
    started = time.perf_counter()
    lines = open(args.json, "w") if args.json else None  # noqa: SIM115 (kept open over the runs)
    with ProcessPoolExecutor(max_workers=args.jobs, mp_context=get_context("spawn")) as pool:
        entries = []
        for entry in pool.map(run_one, jobs):
            entries.append(entry)
            print(f"{entry['request']} seed {entry['seed']}: {entry['outcome']} ({entry['cause']}, "
                  f"{entry['end_reason']}, {entry['wall_s']} s)", file=sys.stderr, flush=True)
            if lines is not None:
                lines.write(json.dumps(entry) + "\n")
                lines.flush()
    if lines is not None:
        lines.close()
    print(table(entries))
    print(f"\n{len(entries)} runs in {time.perf_counter() - started:.0f} s", file=sys.stderr)
    bad = [e for e in entries if e["collisions"] or e["outcome"] in ("undetected", "false_alarm",
                                                                     "motion_in_mode_change")]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
