"""``vinerow plane``: fit the vine-wall plane of one PCD frame (the thesis C++ node, Appendix B.3, on a file).

Contract (other tools depend on it exactly)::

    vinerow plane FILE.pcd [--threshold 0.01] [--no-crop] [--crop-z MIN MAX] [--crop-y MIN MAX] [--seed N] [--json]

``--json`` prints one JSON object ``{"normal": [nx, ny, nz], "offset": d,
"inliers": int, "points": int, "ms": float}``: the unit normal towards the
camera and d of ``n . p + d = 0`` (metres, camera optical frame), the
inlier count at the threshold, the finite points used after cropping, and
the crop-plus-fit time in milliseconds (file reading and the one-off loading
of the compiled kernels excluded).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from vinerow.cli._common import finite_float, nonnegative_int, positive_float, print_json
from vinerow.errors import ConfigError
from vinerow.io.pcd import read_pcd
from vinerow.perception.crop import CropBox
from vinerow.perception.plane import PlaneConfig, fit_plane, warm_up


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "plane",
        help="fit the vine-wall plane of a PCD frame (RANSAC + least-squares refit)",
        description="Fit the dominant plane of a PCD point cloud (ascii, binary or binary_compressed; "
        "x y z used, other fields ignored) in the camera optical frame, as the thesis plane-detection node "
        "does (Appendix B.3): crop box z in (0.1, 1.0) m and y in (-0.6, 0.3) m, RANSAC with a 0.01 m "
        "threshold, least-squares refit on the inliers. Prints the plane n . p + d = 0 with the normal "
        "towards the camera, the inlier count, the points used and the crop+fit time.",
    )
    p.add_argument("file", metavar="FILE.pcd", help="point cloud file (organized or not)")
    p.add_argument(
        "--threshold", type=positive_float, default=0.01, metavar="M", help="inlier distance in metres (default 0.01)"
    )
    p.add_argument("--no-crop", action="store_true", help="use every finite point (no crop box)")
    p.add_argument(
        "--crop-z",
        type=finite_float,
        nargs=2,
        metavar=("MIN", "MAX"),
        help="crop box depth interval in metres (default 0.1 1.0)",
    )
    p.add_argument(
        "--crop-y",
        type=finite_float,
        nargs=2,
        metavar=("MIN", "MAX"),
        help="crop box vertical interval in metres, y down (default -0.6 0.3)",
    )
    p.add_argument("--seed", type=nonnegative_int, default=0, metavar="N", help="random seed (default 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    p.set_defaults(func=run)


def config_from_args(args: argparse.Namespace) -> PlaneConfig:
    """The :class:`PlaneConfig` the arguments ask for (raises ConfigError for inconsistent ones)."""
    if args.no_crop and (args.crop_z is not None or args.crop_y is not None):
        raise ConfigError("--no-crop cannot be combined with --crop-z or --crop-y")
    for flag, pair in (("--crop-z", args.crop_z), ("--crop-y", args.crop_y)):
        if pair is not None and not pair[0] < pair[1]:
            raise ConfigError(f"{flag} MIN MAX needs min < max, got {pair[0]:g} {pair[1]:g}")
    crop: CropBox | None = None
    if not args.no_crop:
        default = CropBox()
        z = tuple(args.crop_z) if args.crop_z is not None else default.z_m
        y = tuple(args.crop_y) if args.crop_y is not None else default.y_m
        crop = CropBox(z_m=(z[0], z[1]), y_m=(y[0], y[1]))
    return PlaneConfig(threshold_m=args.threshold, crop=crop)


def run(args: argparse.Namespace) -> int:
    config = config_from_args(args)
    points = read_pcd(args.file)
    warm_up(np.float32)
    rng = np.random.default_rng(args.seed)
    start = time.perf_counter()
    plane = fit_plane(points, config, rng)
    ms = (time.perf_counter() - start) * 1e3
    if args.json:
        print_json(
            {
                "normal": [float(v) for v in plane.normal],
                "offset": plane.offset_m,
                "inliers": plane.inliers,
                "points": plane.points,
                "ms": ms,
            }
        )
        return 0
    n = plane.normal
    share = 100.0 * plane.inliers / plane.points if plane.points else 0.0
    crop = "no crop" if config.crop is None else f"crop z {config.crop.z_m} y {config.crop.y_m} m"
    print(f"{args.file}: plane n = ({n[0]:+.4f}, {n[1]:+.4f}, {n[2]:+.4f}), d = {plane.offset_m:.4f} m")
    print(
        f"  inliers {plane.inliers} of {plane.points} points ({share:.1f}%) within {config.threshold_m} m, "
        f"rms {plane.rms_m * 1e3:.2f} mm ({crop})"
    )
    print(f"  crop+fit {ms:.3f} ms")
    return 0
