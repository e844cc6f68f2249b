"""Benchmark: the default ``vinerow sim`` scenario at full camera resolution and rate, against real time.

    taskset -c 0,1 .venv/bin/python bench/sim.py [--max-time S] [--seed N] [--full-frames] [--parallel]

Runs the default scenario with the thesis chain, named (the scenario's own is
tracking/cv), along row 0's left face of the 4-row block to its end (640x480
depth frames at 30 Hz, 100 Hz physics, 10 Hz arbiter) once after a warm-up
(numba compile) and prints:

- simulated time, wall time and their ratio (the target is >= 5x real time),
  and the process CPU time with its ratio (what an idle core gives: on this
  shared machine the wall time also counts waiting for the cores);
- time per camera frame of each stage: rendering (ray casting + sensor
  model), perception (crop + plane fit + wall), filter, control, and the
  vehicle (arbiter + robot physics + collision checks, per frame);
- the peer measured in the same run: the same frames rendered at full range
  and full frame (``--full-frames`` off: what ``vinerow sim`` does when
  nothing records the frames is the crop band; the peer is the full frame),
  as a ratio.

The machine is shared by other work; the best of ``--repeats`` renders is
reported for the render-only comparison.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from vinerow.sim.camera import CropHint, DepthCamera
from vinerow.sim.scenarios import get_scenario, run_scenario
from vinerow.sim.world import World


class _Timed:
    """Wrap a bound method and add its wall time to a bucket."""

    def __init__(self, fn: Any, bucket: dict[str, float], key: str) -> None:
        self.fn, self.bucket, self.key = fn, bucket, key

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return self.fn(*args, **kwargs)
        finally:
            self.bucket[self.key] = self.bucket.get(self.key, 0.0) + time.perf_counter() - t0


def _instrumented_run(seed: int, max_time_s: float | None, full_frames: bool) -> tuple[Any, dict[str, float]]:
    import vinerow.sim.scenarios as sc

    bucket: dict[str, float] = {}
    original = sc.build_pipeline

    def build(*args: Any, **kwargs: Any) -> Any:
        pipe = original(*args, **kwargs)
        pipe.fit = _Timed(pipe.fit, bucket, "perception")
        if pipe.filter is not None:
            pipe.filter.update = _Timed(pipe.filter.update, bucket, "filter")
        pipe.controller.step = _Timed(pipe.controller.step, bucket, "control")
        return pipe

    sc.build_pipeline = build
    try:
        result = run_scenario("default", seed=seed, controller="thesis", filter_name="thesis", max_time_s=max_time_s,
                              full_frames=full_frames)
    finally:
        sc.build_pipeline = original
    return result, bucket


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-time", type=float, default=None, help="simulated seconds (default: to the row end)")
    parser.add_argument("--full-frames", action="store_true", help="render every frame in full (recording mode)")
    parser.add_argument("--repeats", type=int, default=200, help="renders per variant in the render comparison")
    args = parser.parse_args()

    # warm-up: compile every kernel (numba caches them on disk too)
    run_scenario("default", seed=args.seed, controller="thesis", filter_name="thesis", max_time_s=1.0)

    cpu0 = time.process_time()
    result, bucket = _instrumented_run(args.seed, args.max_time, args.full_frames)
    cpu_s = time.process_time() - cpu0
    m = result.metrics
    frames = max(1, int(m["frames"]))
    timing = result.extra["timing_ms_per_frame"]
    sim_s, wall_s = float(m["sim_time_s"]), float(m["wall_time_s"])
    print(f"default scenario, seed {args.seed}: {m['end_reason']} after {sim_s:.1f} s simulated, "
          f"{m['distance_m']:.1f} m driven, {frames} frames of 640x480 at 30 Hz"
          f"{' (full frames)' if args.full_frames else ' (crop band)'}")
    print(f"wall time {wall_s:.2f} s  ->  {sim_s / wall_s:.2f}x real time (target >= 5x)")
    print(f"CPU time  {cpu_s:.2f} s  ->  {sim_s / cpu_s:.2f}x real time per CPU second (what an idle core gives; "
          f"the wall figure also counts waiting for the cores other processes hold)")
    try:
        load = Path("/proc/loadavg").read_text().split()[:3]
        print(f"load average during the run: {' '.join(load)} (2 cores)")
    except OSError:
        pass
    print("time per camera frame (ms):")
    print(f"  render      {timing['render']:7.3f}")
    print(f"  perception  {1e3 * bucket.get('perception', 0.0) / frames:7.3f}   (crop + plane fit + wall)")
    print(f"  filter      {1e3 * bucket.get('filter', 0.0) / frames:7.3f}")
    print(f"  control     {1e3 * bucket.get('control', 0.0) / frames:7.3f}")
    print(f"  vehicle     {timing['vehicle']:7.3f}   (arbiter 10 Hz + physics 100 Hz + collision checks)")
    other = 1e3 * wall_s / frames - timing["render"] - timing["pipeline"] - timing["vehicle"]
    print(f"  loop rest   {other:7.3f}   (recording, metrics, progress)")
    print(f"  budget for 5x real time: {1e3 / 30 / 5:.3f} ms per frame")

    # render only: the crop band (vinerow sim) against full frames (recording / --ros), same poses
    world = World.from_spec(get_scenario("default").world(args.seed))
    poses = [world.start_pose(along_m=a) for a in np.linspace(1.0, 29.0, 8)]
    out = np.empty((480, 640, 3), dtype=np.float32)
    rows = {}
    for label, cam, full in (("crop band", DepthCamera(crop=CropHint()), False),
                             ("full frame", DepthCamera(crop=CropHint()), True),
                             ("crop band, 2 threads", DepthCamera(crop=CropHint(), parallel=True), False)):
        rng = np.random.default_rng(0)
        cam.render(world, poses[0], rng, full=full, out=out)
        times = []
        for k in range(args.repeats):
            t0 = time.perf_counter()
            cam.render(world, poses[k % len(poses)], rng, full=full, out=out)
            times.append(time.perf_counter() - t0)
        rows[label] = (1e3 * statistics.median(times), 1e3 * min(times))
    base = rows["crop band"][0]
    print("render only (ms per frame, median / best):")
    for label, (med, best) in rows.items():
        print(f"  {label:<22} {med:7.3f} / {best:7.3f}   ratio to crop band {med / base:5.2f}")


if __name__ == "__main__":
    main()
