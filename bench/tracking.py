"""Tracking controller on the default row against the issue-5 targets, with the thesis chain on the same seeds.

Runs ``vinerow sim``'s default scenario (row 0's left face, 30 m, firm soil, D435 model) with the tracking
controller and the CV filter at each speed and seed, and the thesis chain (B.4 controller on raw walls, its
0.2 m/s) on the same seeds; prints one markdown table and PASS/FAIL per target (worst seed).

    .venv/bin/python bench/tracking.py [--seeds 0-4] [--speeds 0.5 1.0] [--jobs 2] [--no-baseline]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import time
from typing import Any

from missions import parse_seeds  # bench/missions.py, beside this script

# issue 5, "Targets in the simulator": speed -> (lateral RMS, p95, max, heading RMS) limits; None: no target
TARGETS: dict[float, tuple[float | None, float | None, float | None, float | None]] = {
    0.5: (0.02, None, 0.06, 1.0),
    1.0: (0.025, 0.05, None, None),
}
KEYS = ("lateral_error_rms_m", "lateral_error_p95_m", "lateral_error_max_m", "heading_error_rms_deg")


def _run(job: tuple[str, int, float | None]) -> dict[str, Any]:
    from vinerow.sim.scenarios import run_scenario

    kind, seed, speed = job
    t0 = time.perf_counter()
    if kind == "tracking":
        r = run_scenario("default", seed=seed, controller="tracking", filter_name="cv", speed_mps=speed)
    else:
        r = run_scenario("default", seed=seed, controller="thesis", filter_name="none")
    m = r.metrics
    return {"kind": kind, "seed": seed, "speed": speed, **{k: m[k] for k in KEYS},
            "mode_changes": m["mode_changes"], "collisions": m["collisions"], "end": m["end_reason"],
            "time_s": m["sim_time_s"], "wall_s": round(time.perf_counter() - t0, 1)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=parse_seeds, default=parse_seeds("0-4"), help="e.g. 0-4 or 0,3,5")
    ap.add_argument("--speeds", nargs="+", type=float, default=[0.5, 1.0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--no-baseline", action="store_true")
    args = ap.parse_args()
    seeds = args.seeds
    jobs: list[tuple[str, int, float | None]] = [("tracking", s, v) for v in args.speeds for s in seeds]
    if not args.no_baseline:
        jobs += [("thesis", s, None) for s in seeds]
    with mp.get_context("spawn").Pool(args.jobs) as pool:
        rows = pool.map(_run, jobs)
    print("| run | speed | seed | lateral RMS (cm) | p95 (cm) | max (cm) | heading RMS (deg) | mode changes | "
          "collisions | end | time (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        speed = f"{r['speed']:.1f}" if r["speed"] is not None else "0.2"
        print(f"| {r['kind']} | {speed} | {r['seed']} | {100 * r['lateral_error_rms_m']:.2f} | "
              f"{100 * r['lateral_error_p95_m']:.2f} | {100 * r['lateral_error_max_m']:.2f} | "
              f"{r['heading_error_rms_deg']:.2f} | {r['mode_changes']} | {r['collisions']} | {r['end']} | "
              f"{r['time_s']:.0f} |")
    print()
    ok_all = True
    for speed, limits in TARGETS.items():
        mine = [r for r in rows if r["kind"] == "tracking" and r["speed"] == speed]
        if not mine:
            continue
        for key, limit in zip(KEYS, limits, strict=True):
            if limit is None:
                continue
            worst = max(mine, key=lambda r: r[key])
            ok = worst[key] <= limit
            ok_all &= ok
            print(f"{speed:.1f} m/s {key:24s} worst {worst[key]:.4f} (seed {worst['seed']}) <= {limit}: "
                  f"{'PASS' if ok else 'FAIL'}")
        changes = max(r["mode_changes"] for r in mine)
        ok = changes == 0 and all(r["collisions"] == 0 and r["end"] == "row_end" for r in mine)
        ok_all &= ok
        print(f"{speed:.1f} m/s no mode change, no collision, row end reached: {'PASS' if ok else 'FAIL'}")
    base = [r for r in rows if r["kind"] == "thesis"]
    if base:
        mean = sum(r["lateral_error_rms_m"] for r in base) / len(base)
        print(f"thesis chain (same seeds): mean lateral RMS {100 * mean:.2f} cm, "
              f"mode changes {min(r['mode_changes'] for r in base)}-{max(r['mode_changes'] for r in base)}")
    return 0 if ok_all else 1


if __name__ == "__main__":
    raise SystemExit(main())
