"""``vinerow plane``: fit the vine-wall plane of one PCD frame (the thesis C++ node, Appendix B.3, on a file).

Contract (other tools depend on it exactly)::

    vinerow plane FILE.pcd [--threshold 0.01] [--no-crop] [--crop-z MIN MAX] [--crop-y MIN MAX] [--seed N] [--json]

``--json`` prints one JSON object ``{"normal": [nx, ny, nz], "offset": d,
"inliers": int, "points": int, "ms": float}``: the unit normal towards the
camera and d of ``n . p + d = 0`` (metres, camera optical frame), the
inlier count at the threshold, the finite points used after cropping, and
the crop-plus-fit time in milliseconds (file reading and the one-off loading
of the compiled kernels excluded).

Several files (``vinerow plane data/*.pcd``) are fitted one after another
with the same options: one summary per file, or with ``--json`` ONE object
``{"files": [{"file": path, <the five keys above>}, ...], "failed": k}``
where a file that could not be fitted has ``"error": message`` and null
plane fields.  A bad file never stops the others; the exit status is 2 if
any file failed (each failure is also one line on stderr).
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import TYPE_CHECKING, Any

from vinerow.cli._common import accept_negative_numbers, finite_float, nonnegative_int, positive_float, print_json
from vinerow.errors import ConfigError, VinerowError

if TYPE_CHECKING:  # numpy, numba and the fit load when a file is fitted, not for --help
    from vinerow.perception.plane import PlaneConfig

EPILOG = """\
examples:
  vinerow plane frame.pcd
  vinerow plane frame.pcd --json
  vinerow plane frame.pcd --no-crop --threshold 0.02 --seed 3
  vinerow plane frame.pcd --crop-z 0.2 1.5 --crop-y -0.8 0.4
  vinerow plane ../shared/data/*.pcd --json      # several files: {"files": [...], "failed": k}

--json (one file): {"normal": [nx, ny, nz], "offset": d, "inliers": n, "points": m, "ms": t}.
Exit status: 0 plane found, 2 bad input (unreadable or garbled file, bad option, no plane, points along
a line: no unique plane).  Limits (docs/reliability.md): a regular file of at most 4 GiB, 50 million
points, 256 fields, 4096 values a point, 2 GiB of point data."""


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "plane",
        help="fit the vine-wall plane of PCD frames (RANSAC + least-squares refit)",
        description="Fit the dominant plane of a PCD point cloud (ascii, binary or binary_compressed; "
        "x y z used, other fields ignored) in the camera optical frame, as the thesis plane-detection node "
        "does (Appendix B.3): crop box z in (0.1, 1.0) m and y in (-0.6, 0.3) m, RANSAC with a 0.01 m "
        "threshold, least-squares refit on the inliers. Prints the plane n . p + d = 0 with the normal "
        "towards the camera, the inlier count, the points used and the crop+fit time.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    accept_negative_numbers(p)
    p.add_argument("file", metavar="FILE.pcd", help="point cloud file (organized or not)")
    p.add_argument("more_files", nargs="*", metavar="FILE.pcd",
                   help="more files, fitted one after another with the same options")
    p.add_argument(
        "--threshold", type=positive_float, default=0.01, metavar="M", help="inlier distance in metres (default 0.01)"
    )
    p.add_argument("--no-crop", action="store_true", help="use every finite point (no crop box)")
    for flag, what in (("--crop-z", "depth interval in metres (default 0.1 1.0)"),
                       ("--crop-y", "vertical interval in metres, y down (default -0.6 0.3)")):
        p.add_argument(flag, type=finite_float, nargs=2, metavar=("MIN", "MAX"), help=f"crop box {what}")
    p.add_argument("--seed", type=nonnegative_int, default=0, metavar="N", help="random seed (default 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    p.set_defaults(func=run)


def config_from_args(args: argparse.Namespace) -> PlaneConfig:
    """The :class:`PlaneConfig` the arguments ask for (raises ConfigError for inconsistent ones)."""
    from vinerow.perception.crop import CropBox
    from vinerow.perception.plane import PlaneConfig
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


def fit_file(path: str, config: PlaneConfig, seed: int) -> dict[str, Any]:
    """Read one PCD file and fit its plane; the ``--json`` object of one file."""
    import numpy as np

    from vinerow.io.pcd import read_pcd
    from vinerow.perception.degenerate import check_plane_support
    from vinerow.perception.plane import fit_plane, warm_up

    points = read_pcd(path)
    warm_up(np.float32)
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    plane = fit_plane(points, config, rng)
    ms = (time.perf_counter() - start) * 1e3
    check_plane_support(points, plane, config.threshold_m, config.crop)
    return {
        "normal": [float(v) for v in plane.normal],
        "offset": plane.offset_m,
        "inliers": plane.inliers,
        "points": plane.points,
        "ms": ms,
        "_rms_m": plane.rms_m,
    }


def _summary(path: str, res: dict[str, Any], config: PlaneConfig) -> None:
    n = res["normal"]
    share = 100.0 * res["inliers"] / res["points"] if res["points"] else 0.0
    crop = "no crop" if config.crop is None else f"crop z {config.crop.z_m} y {config.crop.y_m} m"
    print(f"{path}: plane n = ({n[0]:+.4f}, {n[1]:+.4f}, {n[2]:+.4f}), d = {res['offset']:.4f} m")
    print(
        f"  inliers {res['inliers']} of {res['points']} points ({share:.1f}%) within {config.threshold_m} m, "
        f"rms {res['_rms_m'] * 1e3:.2f} mm ({crop})"
    )
    print(f"  crop+fit {res['ms']:.3f} ms", flush=True)


def run(args: argparse.Namespace) -> int:
    config = config_from_args(args)
    files = [args.file, *getattr(args, "more_files", [])]
    if len(files) == 1:  # the contract: errors are raised (one line, exit 2), one object or one summary
        res = fit_file(files[0], config, args.seed)
        if args.json:
            del res["_rms_m"]
            print_json(res)
        else:
            _summary(files[0], res, config)
        return 0
    entries: list[dict[str, Any]] = []
    failed = 0
    for path in files:
        try:
            res = fit_file(path, config, args.seed)
        except VinerowError as exc:
            failed += 1
            print(f"vinerow plane: error: {exc}", file=sys.stderr, flush=True)
            entries.append({"file": path, "normal": None, "offset": None, "inliers": None, "points": None,
                            "ms": None, "error": str(exc)})
            continue
        if not args.json:
            _summary(path, res, config)
        del res["_rms_m"]
        entries.append({"file": path, **res})
    if args.json:
        print_json({"files": entries, "failed": failed})
    elif failed:
        print(f"{failed} of {len(files)} files failed", file=sys.stderr)
    return 2 if failed else 0
