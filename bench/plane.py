"""Benchmark: vinerow's crop + plane fit against PCL and Open3D on the same clouds, in the same run.

    taskset -c 0 .venv/bin/python bench/plane.py [--repeats 300] [--peer-repeats 5] [--seeds 5]
                                                 [--seed-base 1000] [--no-real] [--no-o3d]

Frames: (a) synthetic 640x480 D435 side views of a vine wall at 0.6 m
(``vinerow.sim.synthetic``, several seeds and yaws, known truth), with the
thesis crop and without; (b) the real organized 640x480 frames of
``../shared/data`` (no crop: the whole frame, ~210,000-240,000 finite
points; and with the thesis crop); (c) a real-data frame whose dominant plane
holds under 20 % of the points ("mix6", see :func:`mixed_frame`).

Per frame: median and 95th percentile of vinerow's crop+fit time
(``fit_plane`` on the organized float32 array, single thread), accuracy vs
truth (synthetic), inlier counts, and the time of

- PCL: ``pcl_sac_segmentation_plane IN.pcd OUT.pcd -thresh 0.01 -max_it 1000``
  (Debian pcl-tools; the time it prints, which excludes file I/O), on two
  inputs: "organized", the 640x480 frame as the camera gives it with the
  crop-rejected points set to NaN (what B.3 feeds SACSegmentation after
  ``ConditionalRemoval`` with ``setKeepOrganized(true)``), and "dense", only
  the finite points inside the box (the crop done for PCL, for free);
- Open3D: ``segment_plane(distance_threshold=0.01, ransac_n=3,
  num_iterations=1000)`` on the same two inputs (conversion to an Open3D
  cloud excluded; the organized one is run once, it is slow).

PCL's time is the one its tool prints: its own timer around the segmentation,
file reading and writing excluded; a second run with ``-max_it 1`` on the
dense input shows its fixed cost (the model set-up and the inlier selection
with one hypothesis).  Issue 13's targets are printed as same-run ratios per
frame: PCL dense / vinerow (>= 100x on synthetic wall frames; ``--seed-base
7000`` draws frames held out from every tuning run) and vinerow / one pass
over the frame's memory (numpy's sum of the float32 frame; <= 3x).

Ratios are peer median / vinerow median.  Also prints the cost of the single
kernels (one memory pass, one moments pass) and the peak extra memory of one
fit (tracemalloc), and a numpy-only version of the same algorithm for the
"why numba" question.
"""

from __future__ import annotations

import argparse
import gc
import math
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from vinerow.io.pcd import read_pcd, write_pcd
from vinerow.perception import _kernels as kern
from vinerow.perception.crop import NO_CROP_BOUNDS, CropBox, crop_mask, crop_points
from vinerow.perception.plane import PlaneConfig, fit_plane, warm_up
from vinerow.sim.synthetic import synthetic_wall_frame

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
REAL = ("table_scene_mug_stereo_textured.pcd", "milk_cartoon_all_small_clorox.pcd")
PCL = "/usr/bin/pcl_sac_segmentation_plane"
PCL_LINE = re.compile(r"\[done, ([0-9.]+) ms, plane has : ([0-9]+) points\]")
THRESH = 0.01


@dataclass
class Row:
    frame: str
    crop: bool
    points: int
    median_ms: float
    p95_ms: float
    inliers: int
    cpu_median_ms: float = math.nan
    cpu_p95_ms: float = math.nan
    pcl_ms: float = math.nan  # PCL on the organized frame (crop as NaN, as B.3's setKeepOrganized(true))
    pcl_inliers: int = -1
    pcl_dense_ms: float = math.nan  # PCL on the dense cloud of the finite points inside the box
    pcl_dense_inliers: int = -1
    pcl_dense_1it_ms: float = math.nan  # PCL on the dense cloud with -max_it 1: its fixed cost per call
    pcl_dense_cpu_ms: float = math.nan  # the tool's process CPU time (startup and file I/O included)
    pcl_dense_1it_cpu_ms: float = math.nan  # the same with -max_it 1
    mem_ms: float = math.nan  # one pass over the frame's memory (numpy sum of the float32 frame), same run
    o3d_ms: float = math.nan  # Open3D on the organized frame (NaN included)
    o3d_inliers: int = -1
    o3d_dense_ms: float = math.nan  # Open3D on the dense cloud
    o3d_dense_inliers: int = -1
    err_deg: float = math.nan
    err_mm: float = math.nan
    extra: dict[str, float] = field(default_factory=dict)


def mixed_frame() -> np.ndarray:
    """A real-data 640x480 frame in which no plane holds 20 % of the points.

    The frame is cut into 3 x 2 tiles (213 x 240 pixels); tile (r, c) is the
    same tile of the table frame when r + c is even, of the milk frame when
    odd, rotated about its own centroid by a different rotation (about x by
    0, 35, 70, -35, -70, 105 degrees, and about y by 15 degrees times the
    tile index).  Every tile keeps its real sensor noise and NaN pattern,
    and each tile's table becomes a plane of its own: six planes of similar
    size (PCL's plane holds 18 % of the finite points).
    """
    a = read_pcd(DATA / REAL[0])
    b = read_pcd(DATA / REAL[1])
    out = np.full_like(a, np.nan)
    angles_x = [0.0, 35.0, 70.0, -35.0, -70.0, 105.0]
    cols = [0, 213, 426, 640]
    rows = [0, 240, 480]
    for r in range(2):
        for c in range(3):
            idx = r * 3 + c
            src = a if (r + c) % 2 == 0 else b
            tile = src[rows[r] : rows[r + 1], cols[c] : cols[c + 1]].reshape(-1, 3).astype(np.float64)
            ok = np.isfinite(tile).all(axis=1)
            centre = tile[ok].mean(axis=0)
            rot = Rotation.from_euler("xy", [angles_x[idx], 15.0 * idx], degrees=True)
            moved = tile.copy()
            moved[ok] = rot.apply(tile[ok] - centre) + centre
            out[rows[r] : rows[r + 1], cols[c] : cols[c + 1]] = moved.reshape(rows[r + 1] - rows[r], -1, 3)
    return out.astype(np.float32)


def time_fit(points: np.ndarray, config: PlaneConfig, repeats: int) -> tuple[list[float], list[float], object]:
    """Wall-clock and thread-CPU times (ms) of ``repeats`` fits with seeds 0..repeats-1.

    The CPU time (``time.thread_time``) leaves out the time the thread was
    preempted by other processes on the shared cores; the wall time does not.
    """
    wall, cpu = [], []
    plane = None
    gc.disable()
    try:
        for seed in range(repeats):
            rng = np.random.default_rng(seed)
            c0 = time.thread_time()
            t0 = time.perf_counter()
            plane = fit_plane(points, config, rng)
            wall.append((time.perf_counter() - t0) * 1e3)
            cpu.append((time.thread_time() - c0) * 1e3)
    finally:
        gc.enable()
    return wall, cpu, plane


def run_pcl(path: Path, repeats: int, max_it: int = 1000) -> tuple[float, int]:
    """Median of the segmentation time PCL's tool prints (its own timer: file reading and writing excluded)."""
    wall, _cpu, count = run_pcl_cpu(path, repeats, max_it)
    return wall, count


def pcl_startup_cpu_ms(tmp: Path, repeats: int) -> float:
    """The tool's process CPU time on a 100-point plane: its startup, library loading and small-file I/O."""
    path = tmp / "tiny.pcd"
    if not path.exists():
        rng = np.random.default_rng(0)
        pts = np.column_stack([rng.uniform(-0.2, 0.2, (100, 2)), np.full(100, 0.5)]).astype(np.float32)
        write_pcd(path, pts, "binary")
    return run_pcl_cpu(path, repeats)[1]


def run_pcl_cpu(path: Path, repeats: int, max_it: int = 1000) -> tuple[float, float, int]:
    """PCL's printed time, the tool's process CPU time (user + system, ``getrusage``), medians in ms; inliers."""
    times, cpus, counts = [], [], []
    out = path.with_suffix(".out.pcd")
    for _ in range(repeats):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        proc = subprocess.run(
            [PCL, str(path), str(out), "-thresh", str(THRESH), "-max_it", str(max_it)],
            capture_output=True,
            text=True,
            check=True,
        )
        m = PCL_LINE.search(proc.stdout + proc.stderr)
        if m is None:
            raise RuntimeError(f"cannot parse PCL output: {proc.stdout[-300:]}")
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append(1e3 * (after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime))
        times.append(float(m.group(1)))
        counts.append(int(m.group(2)))
    return statistics.median(times), statistics.median(cpus), counts[-1]


def run_o3d(points: np.ndarray, repeats: int) -> tuple[float, int]:
    import open3d as o3d

    o3d.utility.random.seed(0)
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
    times, count = [], -1
    for _ in range(repeats):
        t0 = time.perf_counter()
        _model, inliers = pc.segment_plane(distance_threshold=THRESH, ransac_n=3, num_iterations=1000)
        times.append((time.perf_counter() - t0) * 1e3)
        count = len(inliers)
    return statistics.median(times), count


def numpy_fit(points: np.ndarray, box: CropBox | None, rng: np.random.Generator) -> tuple[np.ndarray, float, int]:
    """The same algorithm in numpy only (crop mask + copy, sampled RANSAC in batches, refit, recount)."""
    rows = points.reshape(-1, 3)
    b = np.asarray(box.bounds() if box else NO_CROP_BOUNDS, dtype=np.float32)
    with np.errstate(invalid="ignore"):
        keep = (
            (rows[:, 0] > b[0]) & (rows[:, 0] < b[1]) & (rows[:, 1] > b[2])
            & (rows[:, 1] < b[3]) & (rows[:, 2] > b[4]) & (rows[:, 2] < b[5])
        )  # fmt: skip
    pts = rows[keep]
    sample = pts[rng.choice(pts.shape[0], size=min(4096, pts.shape[0]), replace=False)]
    best, best_plane, needed, done = -1, None, 1000, 0
    while done < needed:
        tri = sample[rng.integers(0, sample.shape[0], size=(64, 3))].astype(np.float64)
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        nn = np.linalg.norm(n, axis=1)
        good = nn > 1e-12
        n = n[good] / nn[good, None]
        d = -np.einsum("ij,ij->i", n, tri[good, 0])
        counts = (np.abs(sample @ n.T.astype(np.float32) + d.astype(np.float32)) < THRESH).sum(axis=0)
        i = int(np.argmax(counts))
        if counts[i] > best:
            best, best_plane = int(counts[i]), np.append(n[i], d[i])
            w = best / sample.shape[0]
            needed = min(needed, math.ceil(math.log(0.01) / math.log(max(1e-12, 1 - w**3))))
        done += 64
    assert best_plane is not None
    plane = best_plane
    for _ in range(2):
        r = pts @ plane[:3].astype(np.float32) + np.float32(plane[3])
        inl = pts[np.abs(r) < THRESH].astype(np.float64)
        c = inl.mean(axis=0)
        _w, v = np.linalg.eigh(np.cov((inl - c).T))
        plane = np.append(v[:, 0], -v[:, 0] @ c)
    count = int((np.abs(pts @ plane[:3].astype(np.float32) + np.float32(plane[3])) < THRESH).sum())
    return plane[:3], float(plane[3]), count


def peak_memory_bytes(points: np.ndarray, config: PlaneConfig) -> int:
    fit_plane(points, config)
    tracemalloc.start()
    tracemalloc.reset_peak()
    fit_plane(points, config)
    _cur, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


def kernel_costs(points: np.ndarray, repeats: int) -> dict[str, float]:
    flat = points.reshape(-1)
    bounds = np.asarray(CropBox().bounds(), dtype=np.float32)
    nobox = np.asarray(NO_CROP_BOUNDS, dtype=np.float32)
    coef = np.array([0.0, 0.0, -1.0, 0.6, THRESH, 0.0, 0.0, 0.6], dtype=np.float32)
    acc = np.zeros(11)
    blocks = np.empty(flat.shape[0] // 3 // 128 + 1, np.int32)

    def med(fn) -> float:  # type: ignore[no-untyped-def]
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            ts.append((time.perf_counter() - t0) * 1e3)
        return statistics.median(ts)

    return {
        "numpy sum of the frame (one memory pass)": med(lambda: flat.sum()),
        "count_inside (crop test only)": med(lambda: kern.count_inside(flat, bounds)),
        "count_pass, thesis box (crop + distance + count + inside + r^2)": med(
            lambda: kern.count_pass(flat, bounds, coef, False, True, True)
        ),
        "count_pass, no box (finiteness + distance + count + r^2)": med(
            lambda: kern.count_pass(flat, nobox, coef, False, False, False)
        ),
        "moments_pass, thesis box (crop + distance + count + 9 sums)": med(
            lambda: kern.moments_pass(flat, bounds, coef, acc)
        ),
        "census_blocks, thesis box (blocks of 128 points holding a point inside the box)": med(
            lambda: kern.census_blocks(flat, bounds, 128, blocks)
        ),
    }


def call_overhead_us(repeats: int) -> float:
    """Median time (us) of one fit of a 50-point cloud: the per-call Python and dispatch overhead."""
    rng = np.random.default_rng(0)
    tiny = np.column_stack([rng.uniform(-0.2, 0.2, (50, 2)), 0.5 + 0.001 * rng.standard_normal(50)])
    tiny = tiny.astype(np.float32)
    config = PlaneConfig()
    for _ in range(200):
        fit_plane(tiny, config, rng)
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fit_plane(tiny, config, rng)
        ts.append((time.perf_counter() - t0) * 1e6)
    return statistics.median(ts)


def memory_pass_ms(points: np.ndarray, repeats: int) -> float:
    """Median thread CPU time (ms) of one pass over the frame's memory: numpy's sum of the float32 frame."""
    flat = np.ascontiguousarray(points, dtype=np.float32).reshape(-1)
    ts = []
    for _ in range(repeats):
        t0 = time.thread_time()
        flat.sum()
        ts.append((time.thread_time() - t0) * 1e3)
    return statistics.median(ts)


def _print_targets(rows: list[Row]) -> None:
    """Issue 13's two plane-fit targets as same-run ratios per row, in CPU time (PCL dense: its crop for free).

    vinerow: the thread CPU median of its fits; memory pass: the thread CPU median of a numpy sum of the
    frame; PCL: the tool's process CPU time on the dense cloud minus its CPU time on a 100-point cloud (process
    startup, library loading: what is left is reading the file, about 1 ms for 3 MB, and the segmentation).
    Beside it the time PCL prints (its own wall-clock timer around the segmentation; on a loaded machine it
    counts waiting for the cores) and its CPU time with ``-max_it 1`` (on wall frames RANSAC's adaptive count
    stops after a few iterations anyway: most of PCL's cost is the passes over the points, not the iterations).
    """
    print()
    print("| frame | crop | vinerow CPU ms | memory pass ms | fit / memory pass | PCL printed ms "
          "| PCL CPU ms | PCL CPU -max_it 1 ms | PCL startup CPU ms | PCL / vinerow (CPU) |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        startup = r.extra.get("pcl_startup_cpu_ms", math.nan)
        pcl = r.pcl_dense_cpu_ms - startup
        print(f"| {r.frame} | {'thesis' if r.crop else 'none'} | {r.cpu_median_ms:.3f} | {r.mem_ms:.3f} "
              f"| {r.cpu_median_ms / r.mem_ms:.2f} | {fmt(r.pcl_dense_ms, '.1f')} | {fmt(r.pcl_dense_cpu_ms, '.1f')} "
              f"| {fmt(r.pcl_dense_1it_cpu_ms, '.1f')} | {fmt(startup, '.1f')} | {fmt(pcl / r.cpu_median_ms, '.0f')} |")
    syn = [r for r in rows if not math.isnan(r.err_deg) and not math.isnan(r.pcl_dense_cpu_ms)]
    if syn:
        worst = min((r.pcl_dense_cpu_ms - r.extra["pcl_startup_cpu_ms"]) / r.cpu_median_ms for r in syn)
        print(f"synthetic wall frames: smallest PCL dense / vinerow {worst:.0f}x in CPU time (target >= 100x)")
    print(f"largest fit / memory pass {max(r.cpu_median_ms / r.mem_ms for r in rows):.2f}x in CPU time (target <= 3x)")


def fmt(v: float, spec: str = ".3f") -> str:
    return "-" if (isinstance(v, float) and math.isnan(v)) else format(v, spec)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=300, help="timed vinerow fits per frame (seeds 0..N-1)")
    parser.add_argument("--peer-repeats", type=int, default=5, help="PCL runs and Open3D calls per frame")
    parser.add_argument("--seeds", type=int, default=5, help="synthetic frames")
    parser.add_argument("--no-o3d", action="store_true", help="skip Open3D")
    parser.add_argument("--seed-base", type=int, default=1000,
                        help="synthetic frames use seeds seed_base..seed_base+seeds-1 (7000: held-out frames)")
    parser.add_argument("--no-real", action="store_true", help="synthetic frames only (no ../shared/data)")
    args = parser.parse_args()

    have_pcl = Path(PCL).exists()
    have_o3d = False
    if not args.no_o3d:
        try:
            import open3d  # noqa: F401

            have_o3d = True
        except ImportError:
            print("open3d is not installed (pip install '.[bench]'): Open3D column skipped", file=sys.stderr)
    warm_up(np.float32)
    tmp = Path(tempfile.mkdtemp(prefix="vinerow-bench-plane-"))
    rows: list[Row] = []
    yaws = [0.0, 10.0, -15.0, 5.0, 20.0, -8.0, 3.0, 12.0]
    frames: list[tuple[str, np.ndarray, np.ndarray | None, float]] = []
    for s in range(args.seeds):
        f = synthetic_wall_frame(np.random.default_rng(args.seed_base + s), distance_m=0.6,
                                 yaw_deg=yaws[s % len(yaws)])
        frames.append((f"synthetic s{s} yaw {yaws[s % len(yaws)]:+.0f}", f.points, f.normal, f.offset_m))
    if not args.no_real:
        for name in REAL:
            frames.append((name.split("_")[0] + " (real)", read_pcd(DATA / name), None, math.nan))
        frames.append(("mix6 (real, 6 planes)", mixed_frame(), None, math.nan))

    try:
        for label, pts, normal, offset in frames:
            crops = [True, False]
            for crop in crops:
                box = CropBox() if crop else None
                config = PlaneConfig(crop=box)
                try:
                    times, cpu, plane = time_fit(pts, config, args.repeats)
                except Exception as exc:  # a crop may leave too little of a real frame
                    print(f"{label} crop={crop}: {exc}", file=sys.stderr)
                    continue
                assert plane is not None
                row = Row(
                    frame=label,
                    crop=crop,
                    points=plane.points,  # type: ignore[attr-defined]
                    median_ms=statistics.median(times),
                    p95_ms=float(np.percentile(times, 95)),
                    inliers=plane.inliers,  # type: ignore[attr-defined]
                    cpu_median_ms=statistics.median(cpu),
                    cpu_p95_ms=float(np.percentile(cpu, 95)),
                )
                if normal is not None:
                    errs_deg, errs_mm = [], []
                    for seed in range(min(args.repeats, 50)):
                        p = fit_plane(pts, config, np.random.default_rng(seed))
                        errs_deg.append(math.degrees(math.acos(min(1.0, abs(float(p.normal @ normal))))))
                        errs_mm.append(abs(p.offset_m - offset) * 1e3)
                    row.err_deg = statistics.median(errs_deg)
                    row.err_mm = statistics.median(errs_mm)
                kept = crop_points(pts, box)
                organized = pts.copy()
                if box is not None:
                    organized[~crop_mask(pts, box)] = np.nan
                dense_pcd = tmp / f"frame{len(rows)}_dense.pcd"
                organized_pcd = tmp / f"frame{len(rows)}_organized.pcd"
                write_pcd(dense_pcd, kept, "binary")
                write_pcd(organized_pcd, organized, "binary")
                if have_pcl:
                    row.pcl_ms, row.pcl_inliers = run_pcl(organized_pcd, args.peer_repeats)
                    row.pcl_dense_ms, row.pcl_dense_cpu_ms, row.pcl_dense_inliers = run_pcl_cpu(
                        dense_pcd, args.peer_repeats)
                    row.pcl_dense_1it_ms, row.pcl_dense_1it_cpu_ms, _ = run_pcl_cpu(dense_pcd, args.peer_repeats, 1)
                    row.extra["pcl_startup_cpu_ms"] = pcl_startup_cpu_ms(tmp, args.peer_repeats)
                row.mem_ms = memory_pass_ms(pts, args.repeats)
                if have_o3d:
                    row.o3d_ms, row.o3d_inliers = run_o3d(organized.reshape(-1, 3), 1)
                    row.o3d_dense_ms, row.o3d_dense_inliers = run_o3d(kept, args.peer_repeats)
                rows.append(row)
                print(
                    f"{label:32s} crop={crop!s:5s} pts {row.points:6d} med {row.median_ms:.3f} "
                    f"p95 {row.p95_ms:.3f} ms (cpu {row.cpu_median_ms:.3f} / {row.cpu_p95_ms:.3f})  inl {row.inliers} "
                    f"pcl {row.pcl_inliers} ({fmt(row.pcl_ms, '.1f')} ms) "
                    f"dense {row.pcl_dense_inliers} ({fmt(row.pcl_dense_ms, '.1f')} ms) "
                    f"o3d {row.o3d_inliers} ({fmt(row.o3d_ms, '.1f')} ms) "
                    f"dense {row.o3d_dense_inliers} ({fmt(row.o3d_dense_ms, '.1f')} ms)",
                    file=sys.stderr,
                    flush=True,
                )

        # numpy-only version and kernel costs on the first synthetic frame
        syn = frames[0][1]
        np_times = []
        for seed in range(20):
            t0 = time.perf_counter()
            numpy_fit(syn, CropBox(), np.random.default_rng(seed))
            np_times.append((time.perf_counter() - t0) * 1e3)
        costs = kernel_costs(syn, args.repeats)
        peak = peak_memory_bytes(syn, PlaneConfig())
        peak_nocrop = peak_memory_bytes(frames[min(args.seeds, len(frames) - 1)][1], PlaneConfig(crop=None))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    print()
    print("| frame | crop | points | median ms | p95 ms | CPU median ms | CPU p95 ms | inliers "
          "| normal err deg | offset err mm |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r.frame} | {'thesis' if r.crop else 'none'} | {r.points} | {r.median_ms:.3f} | {r.p95_ms:.3f} "
            f"| {r.cpu_median_ms:.3f} | {r.cpu_p95_ms:.3f} "
            f"| {r.inliers} | {fmt(r.err_deg, '.4f')} | {fmt(r.err_mm, '.3f')} |"
        )
    print()
    print("Peers (same frames, same run). 'organized': the 640x480 frame as the camera gives it, crop-rejected "
          "points set to NaN as B.3 does; 'dense': only the finite points inside the box, peer's crop for free.")
    print()
    print("| frame | crop | PCL org. inliers | PCL org. ms | x | PCL dense inliers | PCL dense ms | x "
          "| O3D org. inliers | O3D org. ms | x | O3D dense inliers | O3D dense ms | x |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        v = r.median_ms
        print(
            f"| {r.frame} | {'thesis' if r.crop else 'none'} "
            f"| {r.pcl_inliers} | {fmt(r.pcl_ms, '.1f')} | {fmt(r.pcl_ms / v, '.0f')} "
            f"| {r.pcl_dense_inliers} | {fmt(r.pcl_dense_ms, '.1f')} | {fmt(r.pcl_dense_ms / v, '.0f')} "
            f"| {r.o3d_inliers} | {fmt(r.o3d_ms, '.1f')} | {fmt(r.o3d_ms / v, '.0f')} "
            f"| {r.o3d_dense_inliers} | {fmt(r.o3d_dense_ms, '.1f')} | {fmt(r.o3d_dense_ms / v, '.0f')} |"
        )
    print()
    print(
        f"worst median {max(r.median_ms for r in rows):.3f} ms, "
        f"worst p95 {max(r.p95_ms for r in rows):.3f} ms (wall clock)"
    )
    print(
        f"worst CPU median {max(r.cpu_median_ms for r in rows):.3f} ms, "
        f"worst CPU p95 {max(r.cpu_p95_ms for r in rows):.3f} ms (thread CPU time)"
    )
    for label, attr in (("PCL organized", "pcl_ms"), ("PCL dense", "pcl_dense_ms"),
                        ("Open3D organized", "o3d_ms"), ("Open3D dense", "o3d_dense_ms")):  # fmt: skip
        ratios = [getattr(r, attr) / r.median_ms for r in rows if not math.isnan(getattr(r, attr))]
        if ratios:
            print(f"smallest ratio vs {label}: {min(ratios):.0f}x")
    _print_targets(rows)
    syn_rows = [r for r in rows if not math.isnan(r.err_deg)]
    if syn_rows:
        print(
            f"synthetic accuracy (median over seeds): normal {statistics.median(r.err_deg for r in syn_rows):.4f} deg,"
            f" offset {statistics.median(r.err_mm for r in syn_rows):.3f} mm"
        )
    short = [
        r.frame + (" crop" if r.crop else "")
        for r in rows
        if r.pcl_inliers >= 0 and r.inliers < max(r.pcl_inliers, r.pcl_dense_inliers)
    ]
    print(f"frames with fewer inliers than PCL (either input): {', '.join(short) if short else 'none'}")
    print(f"numpy-only version of the same algorithm (synthetic, crop): median {statistics.median(np_times):.1f} ms")
    for name, ms in costs.items():
        print(f"kernel: {name}: {ms:.3f} ms")
    print(f"per-call overhead (fit of a 50-point cloud, median of 5000): {call_overhead_us(5000):.1f} us")
    frame_bytes = syn.nbytes
    print(
        f"peak extra memory of one fit (tracemalloc): {peak / 1024:.0f} KiB with crop, {peak_nocrop / 1024:.0f} KiB "
        f"without (frame itself {frame_bytes / 1024:.0f} KiB; ratio {max(peak, peak_nocrop) / frame_bytes:.3f})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
