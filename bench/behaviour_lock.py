"""Behaviour lock: the metrics of a fixed set of simulator runs, written once and compared after a refactor.

    .venv/bin/python bench/behaviour_lock.py --write docs/lock/metrics.json           # before the change
    .venv/bin/python bench/behaviour_lock.py --check docs/lock/metrics.json           # after: exit 1 on a difference
    .venv/bin/python bench/behaviour_lock.py --check docs/lock/metrics.json --runs default/0/thesis/thesis

A run is ``scenario/seed/controller/filter`` (``-`` for the scenario's own
choice); the default set is the issue-12 lock: the default scenario with the
thesis chain and with the tracking controller and CV filter, and the
whole-block mission on seeds 0-4.  Every metric except the wall-clock ones
(``wall_time_s``, ``realtime_factor``) must be equal; floats are compared
exactly after the rounding the metrics already carry, so any change of
behaviour shows.  Runs go to a process pool (``--jobs``, default 2).
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any

LOCK_RUNS = (
    "default/0/thesis/thesis",
    "default/0/tracking/cv",
    *(f"block/{seed}/-/-" for seed in range(5)),
)
CLOCK_KEYS = frozenset({"wall_time_s", "realtime_factor", "timing_ms_per_frame"})


def _strip(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _strip(v) for k, v in value.items() if k not in CLOCK_KEYS}
    if isinstance(value, list):
        return [_strip(v) for v in value]
    return value


def run_one(spec: str) -> tuple[str, dict[str, Any]]:
    from vinerow.io.jsonable import to_jsonable
    from vinerow.sim.scenarios import run_scenario

    scenario, seed, controller, filter_name = spec.split("/")
    result = run_scenario(scenario, int(seed), controller=None if controller == "-" else controller,
                          filter_name=None if filter_name == "-" else filter_name)
    metrics = json.loads(json.dumps(to_jsonable(result.metrics)))
    return spec, _strip(metrics)


def differences(old: Any, new: Any, path: str = "") -> list[str]:
    """Every path where two JSON values differ."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for key in sorted(set(old) | set(new)):
            if key not in old or key not in new:
                out.append(f"{path}/{key}: only in {'new' if key in new else 'old'}")
            else:
                out += differences(old[key], new[key], f"{path}/{key}")
        return out
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        return [d for i, (a, b) in enumerate(zip(old, new, strict=True)) for d in differences(a, b, f"{path}[{i}]")]
    return [] if old == new else [f"{path}: {old!r} -> {new!r}"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--write", type=Path, help="run and write the metrics to this JSON file")
    mode.add_argument("--check", type=Path, help="run and compare with this JSON file")
    parser.add_argument("--runs", nargs="+", default=list(LOCK_RUNS), help="scenario/seed/controller/filter")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args(argv)
    with ProcessPoolExecutor(max_workers=args.jobs, mp_context=get_context("spawn")) as pool:
        results = dict(pool.map(run_one, args.runs))
    if args.write is not None:
        args.write.parent.mkdir(parents=True, exist_ok=True)
        args.write.write_text(json.dumps(results, indent=1, sort_keys=True) + "\n")
        print(f"wrote {len(results)} runs to {args.write}")
        return 0
    stored = json.loads(args.check.read_text())
    failed = 0
    for spec, metrics in results.items():
        if spec not in stored:
            print(f"{spec}: not in {args.check}")
            failed += 1
            continue
        diff = differences(stored[spec], metrics)
        print(f"{spec}: {'identical' if not diff else f'{len(diff)} differences'}")
        for line in diff[:20]:
            print(f"  {line}")
        failed += bool(diff)
    print(f"{len(results) - failed} of {len(results)} runs identical")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
