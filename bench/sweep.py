"""Benchmark: a 20-run ``vinerow sweep`` on a LocalCluster of 1 worker and of 2 workers; the time ratio.

    .venv/bin/python bench/sweep.py [--runs 20] [--max-time 10] [--workers 1 2] [--json]

The sweep is the ``straight`` scenario with ``--max-time`` simulated seconds
per run (a few seconds of wall time each) over ``--runs`` seeds.  For each
worker count a fresh LocalCluster (one thread per worker process, 127.0.0.1,
no dashboard) is started and every worker runs a 1 s warm-up simulation
first (numba loads or compiles its kernels), so the timed part is the sweep
alone.  Printed per worker count: ``runs_s`` (submit to the last run
recorded in runs.jsonl), the sum of the runs' own wall times (the work) and
of their CPU times (what the work needs of a core: when it is well below the
work, the runs waited for busy cores), the
scheduling overhead (runs_s x workers - work, as a fraction of the work), the
ratio of runs_s to the 1-worker runs_s (the target for 2 workers: at most
0.55), and ``total_s`` with its ratio (runs_s plus writing the summary and
its plots, the same fixed cost for every worker count).  The load average
is printed too: the machine may be shared, and a busy core stretches every
run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

from vinerow.sweep import connect, execute, parse_spec, plan_sweep, warm_up
from vinerow.sweep.store import read_records


def cpu_model() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return platform.processor() or "unknown"
    for line in out.splitlines():
        if line.startswith("Model name:"):
            return line.split(":", 1)[1].strip()
    return "unknown"


def one(workers: int, runs: int, max_time_s: float) -> dict[str, Any]:
    spec = parse_spec({"seeds": {"count": runs}, "parameters": {"scenario": "straight", "max_time_s": max_time_s}})
    with tempfile.TemporaryDirectory(prefix="vinerow-bench-sweep-") as tmp, connect(workers=workers) as client:
        client.wait_for_workers(workers, timeout=300)
        warm = client.run(warm_up)  # every worker, before the clock starts
        plan = plan_sweep(spec, Path(tmp))
        load_before = os.getloadavg()[0]
        last: list[float] = []
        start = time.perf_counter()
        outcome = execute(plan, client, on_record=lambda _record: last.append(time.perf_counter()))
        total = time.perf_counter() - start
        wall = last[-1] - start
        records = read_records(Path(tmp) / "runs.jsonl")
        work = sum(float(r["wall_s"]) for r in records)
        cpu = sum(float(r["cpu_s"]) for r in records)
    if outcome.ran != runs or outcome.failed:
        raise SystemExit(f"bench/sweep.py: expected {runs} successful runs, got {outcome}")
    return {"workers": workers, "wall_s": wall, "total_s": total, "work_s": work, "cpu_s": cpu,
            "overhead": (wall * workers - work) / work,
            "warm_up_s": sorted(round(v, 2) for v in warm.values()), "load_before": load_before,
            "load_after": os.getloadavg()[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--max-time", type=float, default=10.0, help="simulated seconds per run (default 10)")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = [one(w, args.runs, args.max_time) for w in args.workers]
    base = rows[0]["wall_s"]
    base_total = rows[0]["total_s"]
    for r in rows:
        r["ratio"] = r["wall_s"] / base
        r["total_ratio"] = r["total_s"] / base_total
    result = {"cpu": cpu_model(), "cores": os.cpu_count(), "runs": args.runs, "max_time_s": args.max_time,
              "rows": rows}
    if args.json:
        print(json.dumps(result))
        return
    print(f"CPU: {result['cpu']} ({result['cores']} cores); {args.runs} runs of straight, {args.max_time:g} s "
          f"simulated each")
    print("workers  runs_s  work_s   cpu_s  overhead  ratio  total_s  ratio  load(before/after)")
    for r in rows:
        print(f"{r['workers']:7d} {r['wall_s']:7.1f} {r['work_s']:7.1f} {r['cpu_s']:7.1f} {100 * r['overhead']:8.1f}% "
              f"{r['ratio']:6.3f} {r['total_s']:8.1f} {r['total_ratio']:6.3f}  "
              f"{r['load_before']:.1f}/{r['load_after']:.1f}")


if __name__ == "__main__":
    main()
