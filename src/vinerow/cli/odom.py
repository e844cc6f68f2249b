"""``vinerow odom FILE.csv [--json] [--plot FILE]``: wheel odometry from an encoder log."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from vinerow.cli._args import add_command
from vinerow.cli._common import check_plot_path, existing_file, fraction, print_json
from vinerow.errors import InputError
from vinerow.estimation.odometry import (
    CSV_HEADER,
    MAX_LOG_LINES,
    MAX_STAMP_S,
    MIN_USED_FRACTION,
    OdometryResult,
    odometry_from_bytes,
)
from vinerow.files import read_regular_file

DESCRIPTION = f"""\
Dead-reckon the robot's pose from a wheel-encoder log (thesis Appendix B.6, corrected).
The CSV needs the header `{",".join(CSV_HEADER)}`: stamp in seconds, the four encoder
counters (RL, RR, FR, FL; counting up when that wheel rolls forward; 32-bit wrap-around is
handled), the steering mode in force (2wd, 4wd, side, circ) and the thesis steering word W
(-1 right, 0 straight, 1 left at the 30 deg lock; in side mode -1 = sideways, 0 = wheels
straight).  Numbers are plain decimals (12.5, -3, 1e-3; no 1_000, inf or nan), |stamp| <= {MAX_STAMP_S:g} s.
Malformed lines, stamps out of order (of the well-formed lines the longest run of increasing stamps is
used, so one absurd stamp costs one line) and counter glitches are skipped, counted and reported on
stderr; a log of which fewer than --min-used (default {MIN_USED_FRACTION:g}) of the data lines are usable is
refused.  At most {MAX_LOG_LINES:,} lines.  Prints the final pose (start at 0, 0, 0)."""

EPILOG = """\
examples:
  vinerow odom enc.csv
  vinerow odom enc.csv --json
  vinerow odom enc.csv --plot path.png

--json prints ONE object: x, y (m), yaw (rad), skipped (lines not used), lines, used_fraction,
distance_m, stamp (s, of the last reading) and covariance (3x3 of x, y, yaw).

exit status: 0 pose computed (skipped lines are a warning on stderr), 1 the plot could not be written,
2 bad input (no such file, bad header, too few usable lines, bad --plot path)."""


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(subparsers, "odom", "wheel odometry from an encoder CSV log", DESCRIPTION, EPILOG)
    parser.add_argument("file", type=existing_file, metavar="FILE.csv", help="encoder log")
    parser.add_argument("--json", action="store_true", help="print one JSON object: x, y, yaw, skipped, ...")
    parser.add_argument("--plot", type=Path, metavar="FILE", help="save a plot of the path (png, pdf, svg)")
    parser.add_argument("--min-used", type=fraction, default=MIN_USED_FRACTION, metavar="F",
                        help=f"refuse a log of which fewer than this fraction of the data lines are usable "
                             f"(default {MIN_USED_FRACTION:g})")
    parser.set_defaults(func=run)


def _plot(result: OdometryResult, path: Path) -> None:
    from vinerow.io.plots import figure_odometry  # matplotlib only when a plot is asked for

    figure_odometry(result, path)


MAX_LOG_BYTES = 4 << 30  # 4 GiB: MAX_LOG_LINES lines of about 80 characters


def _check_utf8(data: bytes, path: Path) -> None:
    """Refuse a file that is not UTF-8 text (checked only when it holds a non-ASCII byte: a log is ASCII)."""
    import numpy as np

    if not np.any(np.frombuffer(data, dtype=np.uint8) >= 0x80):
        return
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"cannot read {path}: not a text (UTF-8) CSV file "
                         f"(byte {exc.start} is 0x{data[exc.start]:02x})") from None


def run(args: argparse.Namespace) -> int:
    path: Path = args.file
    if args.plot is not None:
        check_plot_path(args.plot)  # before the work: a bad --plot loses nothing
    data = read_regular_file(path, MAX_LOG_BYTES, "encoder log", InputError)
    _check_utf8(data, path)
    result = odometry_from_bytes(data, min_used_fraction=args.min_used)
    if result.skipped:
        print(f"vinerow odom: warning: {result.skipped} of {result.lines} lines skipped", file=sys.stderr)
        for reason in result.warnings[:10]:
            print(f"  {reason}", file=sys.stderr)
        if result.skipped > 10:
            print(f"  ... and {result.skipped - 10} more", file=sys.stderr)
    if args.plot is not None:
        _plot(result, args.plot)
    pose = result.final.pose
    if args.json:
        print_json(
            {
                "x": pose.x_m,
                "y": pose.y_m,
                "yaw": pose.yaw_rad,
                "skipped": result.skipped,
                "lines": result.lines,
                "used_fraction": result.used / result.lines,
                "distance_m": result.final.distance_m,
                "stamp": result.final.stamp_s,
                "covariance": result.final.covariance,
            }
        )
    else:
        print(
            f"x = {pose.x_m:.4f} m  y = {pose.y_m:.4f} m  yaw = {pose.yaw_rad:.4f} rad "
            f"({math.degrees(pose.yaw_rad):.2f} deg)  distance = {result.final.distance_m:.3f} m  "
            f"lines = {result.lines}  skipped = {result.skipped}"
        )
    return 0
