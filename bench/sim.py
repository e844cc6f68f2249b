"""Benchmark: a ``vinerow sim`` scenario at full camera resolution and rate, against real time, in CPU time.

    taskset -c 0,1 .venv/bin/python bench/sim.py [--scenario default|block] [--max-time S] [--seed N]
                                                  [--full-frames] [--repeats N]

``default`` (the default) runs the default scenario with the thesis chain,
named (the scenario's own is tracking/cv), along row 0's left face of the
4-row block to its end; ``block`` runs the whole-block mission with the
scenario's own chain (mission/cv).  640x480 depth frames at 30 Hz, 100 Hz
physics, 10 Hz arbiter, once after a warm-up (numba compile).  Prints:

- the CPU model (``/proc/cpuinfo``), the load average before and after;
- simulated time, the process CPU time (``time.process_time``) and their
  ratio, against the targets of issue 13 (>= 10x real time for ``default``,
  >= 8x for ``block``, on one core: 3.33 ms per camera frame for everything),
  and the wall-clock ratio (on this shared machine the wall time also counts
  waiting for the cores other processes hold);
- CPU time per camera frame of each stage (``time.thread_time``, the loop's
  clock in this run): rendering (ray casting + sensor model), perception
  split into the plane fit (crop folded in) and the coverage screening
  (``perception.quality.plane_coverage``; ``plane_quality`` in older
  trees), wall + filter, control, the vehicle (arbiter + robot physics)
  and the rest of the loop (collision checks, odometry, recording);
- the render-only peers, same poses, same run: the crop band that
  ``vinerow sim`` renders when nothing records the frames, the full frame
  (``--full-frames``, recording), and the crop band on two numba threads.

The machine is shared by other work: quote the CPU figures and same-run
ratios; the best of ``--repeats`` renders is reported beside the median.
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

TARGETS = {"default": 10.0, "block": 8.0}  # issue 13: x real time per CPU second, one core


class _Timed:
    """Wrap a callable and add its thread CPU time to a bucket."""

    def __init__(self, fn: Any, bucket: dict[str, float], key: str) -> None:
        self.fn, self.bucket, self.key = fn, bucket, key

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        t0 = time.thread_time()
        try:
            return self.fn(*args, **kwargs)
        finally:
            self.bucket[self.key] = self.bucket.get(self.key, 0.0) + time.thread_time() - t0


def _chain(scenario: str) -> tuple[str | None, str | None]:
    """The controller and filter the benchmark names: the thesis chain for default, the scenario's own else."""
    return ("thesis", "thesis") if scenario == "default" else (None, None)


def _instrumented_run(scenario: str, seed: int, max_time_s: float | None,
                      full_frames: bool) -> tuple[Any, dict[str, float]]:
    """One run with the loop's clock on thread CPU time and the perception stages wrapped in timers."""
    import vinerow.pipeline as pl
    import vinerow.sim.scenarios as sc

    bucket: dict[str, float] = {}
    original_build, original_loop = sc.build_pipeline, sc.run_closed_loop
    screening = "plane_coverage" if hasattr(pl, "plane_coverage") else "plane_quality"  # older trees: the latter
    original_fit, original_quality = pl.fit_plane, getattr(pl, screening)

    def build(*args: Any, **kwargs: Any) -> Any:
        pipe = original_build(*args, **kwargs)
        pipe.fit = _Timed(pipe.fit, bucket, "perception")
        if pipe.filter is not None:
            pipe.filter.update = _Timed(pipe.filter.update, bucket, "filter")
        pipe.controller.step = _Timed(pipe.controller.step, bucket, "control")
        return pipe

    def loop(*args: Any, **kwargs: Any) -> Any:
        kwargs["clock"] = time.thread_time
        return original_loop(*args, **kwargs)

    sc.build_pipeline, sc.run_closed_loop = build, loop
    pl.fit_plane = _Timed(original_fit, bucket, "fit")  # type: ignore[assignment]
    setattr(pl, screening, _Timed(original_quality, bucket, "quality"))
    controller, filter_name = _chain(scenario)
    try:
        result = run_scenario(scenario, seed=seed, controller=controller, filter_name=filter_name,
                              max_time_s=max_time_s, full_frames=full_frames)
    finally:
        sc.build_pipeline, sc.run_closed_loop = original_build, original_loop
        pl.fit_plane = original_fit  # type: ignore[assignment]
        setattr(pl, screening, original_quality)
    return result, bucket


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def _load() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "-"


def _print_stages(bucket: dict[str, float], timing: dict[str, float], frames: int, cpu_s: float) -> None:
    ms = {k: 1e3 * v / frames for k, v in bucket.items()}
    fit, quality = ms.get("fit", 0.0), ms.get("quality", 0.0)
    print("CPU time per camera frame (ms):")
    print(f"  render      {timing['render']:7.3f}   (ray casting + sensor model)")
    print(f"  plane fit   {fit:7.3f}   (crop folded in)")
    print(f"  coverage    {quality:7.3f}   (perception.quality.plane_coverage screening)")
    print(f"  wall        {ms.get('perception', 0.0) - fit - quality:7.3f}   (plane -> wall, checks)")
    print(f"  filter      {ms.get('filter', 0.0):7.3f}")
    print(f"  control     {ms.get('control', 0.0):7.3f}")
    print(f"  vehicle     {timing['vehicle']:7.3f}   (arbiter 10 Hz + physics 100 Hz)")
    other = 1e3 * cpu_s / frames - timing["render"] - timing["pipeline"] - timing["vehicle"]
    print(f"  loop rest   {other:7.3f}   (collision checks, odometry, recording, Python)")
    print(f"  total       {1e3 * cpu_s / frames:7.3f}   (process CPU time / frames)")


def _render_peers(scenario: str, seed: int, repeats: int) -> None:
    """Render only: the crop band (vinerow sim) against full frames (recording / --ros), same poses."""
    world = World.from_spec(get_scenario(scenario).world(seed))
    poses = [world.start_pose(along_m=a) for a in np.linspace(1.0, 29.0, 8)]
    out = np.empty((480, 640, 3), dtype=np.float32)
    rows = {}
    for label, cam, full in (("crop band", DepthCamera(crop=CropHint()), False),
                             ("full frame", DepthCamera(crop=CropHint()), True),
                             ("crop band, 2 threads", DepthCamera(crop=CropHint(), parallel=True), False)):
        rng = np.random.default_rng(0)
        cam.render(world, poses[0], rng, full=full, out=out)
        times = []
        for k in range(repeats):
            t0 = time.thread_time()
            cam.render(world, poses[k % len(poses)], rng, full=full, out=out)
            times.append(time.thread_time() - t0)
        rows[label] = (1e3 * statistics.median(times), 1e3 * min(times))
    base = rows["crop band"][0]
    print("render only (CPU ms per frame, median / best):")
    for label, (med, best) in rows.items():
        print(f"  {label:<22} {med:7.3f} / {best:7.3f}   ratio to crop band {med / base:5.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", choices=sorted(TARGETS), default="default")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-time", type=float, default=None, help="simulated seconds (default: to the end)")
    parser.add_argument("--full-frames", action="store_true", help="render every frame in full (recording mode)")
    parser.add_argument("--repeats", type=int, default=200, help="renders per variant in the render comparison")
    args = parser.parse_args()

    controller, filter_name = _chain(args.scenario)
    # warm-up: compile every kernel (numba caches them on disk too)
    run_scenario(args.scenario, seed=args.seed, controller=controller, filter_name=filter_name, max_time_s=1.0)

    print(f"CPU: {_cpu_model()}; load average before: {_load()} (2 cores)")
    cpu0, wall0 = time.process_time(), time.perf_counter()
    result, bucket = _instrumented_run(args.scenario, args.seed, args.max_time, args.full_frames)
    cpu_s, wall_s = time.process_time() - cpu0, time.perf_counter() - wall0
    m = result.metrics
    frames = max(1, int(m["frames"]))
    sim_s = float(m["sim_time_s"])
    target = TARGETS[args.scenario]
    print(f"{args.scenario} scenario, seed {args.seed}, {m['controller']}/{m['filter']}: {m['end_reason']} after "
          f"{sim_s:.1f} s simulated, {m['distance_m']:.1f} m driven, {frames} frames of 640x480 at 30 Hz"
          f"{' (full frames)' if args.full_frames else ' (crop band)'}")
    print(f"CPU time  {cpu_s:.2f} s  ->  {sim_s / cpu_s:.2f}x real time per CPU second (target >= {target:g}x: "
          f"{1e3 / 30 / target:.2f} ms per frame)")
    print(f"wall time {wall_s:.2f} s  ->  {sim_s / wall_s:.2f}x real time (counts the waits for the shared cores); "
          f"load average after: {_load()} (2 cores)")
    _print_stages(bucket, result.extra["timing_ms_per_frame"], frames, cpu_s)
    _render_peers(args.scenario, args.seed, args.repeats)


if __name__ == "__main__":
    main()
