"""Helpers shared by subcommands: argument types, JSON output, file checks."""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any, NoReturn

from vinerow.errors import InputError


def existing_file(text: str) -> Path:
    """argparse type: a path that must exist and be a regular file."""
    path = Path(text)
    if not path.exists():
        raise argparse.ArgumentTypeError(f"no such file: {text}")
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"not a regular file: {text}")
    return path


def _plain_number(text: str, kind: type[int] | type[float], what: str) -> Any:
    """``kind(text)`` for a plain decimal (Python also reads ``1_000``); ArgumentTypeError naming ``what``."""
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not {what}: {text!r}") from None
    if "_" in text:
        raise argparse.ArgumentTypeError(f"not a plain number: {text!r}")
    return value


def finite_float(text: str) -> float:
    value: float = _plain_number(text, float, "a number")
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite: {text!r}")
    return value


def positive_float(text: str) -> float:
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be positive: {text!r}")
    return value


def fraction(text: str) -> float:
    """argparse type: a number in [0, 1]."""
    value = finite_float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1]: {text!r}")
    return value


def out_path(text: str) -> Path:
    """argparse type of ``--out``: a path, never empty (``--out ""`` would mean the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("empty path (give a folder name, e.g. --out runs/day1)")
    return Path(text)


def nonnegative_int(text: str) -> int:
    value: int = _plain_number(text, int, "a whole number")
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0: {text!r}")
    return value


def positive_int(text: str) -> int:
    value = nonnegative_int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1: {text!r}")
    return value


def print_json(obj: Any) -> None:
    """Print one JSON object on stdout (numpy values converted, NaN/inf as null)."""
    from vinerow.io.jsonable import to_jsonable  # numpy: not at start-up (vinerow --help)

    json.dump(to_jsonable(obj), sys.stdout, allow_nan=False)
    sys.stdout.write("\n")


def _refuse_file(path: Path, flag: str) -> None:
    if path.exists() and not path.is_dir():
        raise InputError(f"{flag} {path} exists and is not a folder")


def ensure_out_dir(path: Path, flag: str = "--out") -> Path:
    """Create an output folder and check that a file can be written in it.

    Called BEFORE the work starts, so that a bad ``--out`` costs nothing: a path
    that is an existing file, a folder that cannot be created (missing parent
    on a read-only file system, /proc, ...) or a folder that refuses a file
    raise :class:`InputError` with one line naming the flag.
    """
    from vinerow.io.atomic import prepare_out_dir

    return prepare_out_dir(path, flag)


def check_out_dir(path: Path, flag: str = "--out") -> Path:
    """Check, BEFORE the work starts and without creating anything, that ``path`` can become an output folder.

    The path must be a folder or not exist yet; its nearest existing ancestor
    must be a folder in which a file can be created (tried for real).  Raises :class:`InputError`.
    """
    from vinerow.io.atomic import probe_write

    _refuse_file(path, flag)
    probe_dir = path.absolute()
    while not probe_dir.exists():
        probe_dir = probe_dir.parent
    if not probe_dir.is_dir():
        raise InputError(f"{flag} {path}: {probe_dir} is not a folder")
    try:
        probe_write(probe_dir)
    except OSError as exc:
        raise InputError(f"{flag} {path}: cannot write in {probe_dir} ({exc.strerror or exc})") from None
    return path


# Extensions matplotlib's Agg/PDF/SVG/PS backends write (Figure.canvas.get_supported_filetypes()).
PLOT_FORMATS = ("png", "pdf", "svg", "svgz", "eps", "ps", "jpg", "jpeg", "tif", "tiff", "webp", "pgf")


def check_plot_path(path: Path, flag: str = "--plot") -> Path:
    """Refuse a plot path that cannot be written, before any work is done."""
    suffix = path.suffix.lower().lstrip(".")
    if suffix not in PLOT_FORMATS:
        raise InputError(f"{flag} {path}: unknown image format {suffix or '(no extension)'!r}; "
                         f"use one of {', '.join(PLOT_FORMATS)}")
    if path.is_dir():
        raise InputError(f"{flag} {path} is a folder")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{flag} {path}: folder {parent} does not exist")
    if path.exists() and not os.access(path, os.W_OK):
        raise InputError(f"{flag} {path}: not writable")
    return path


def progress_bar(*, total: float | None, desc: str, unit: str, enabled: bool = True, **kwargs: Any) -> Any:
    """A tqdm bar on stderr that stays readable in logs and pipes.

    On a terminal: redrawn at most twice a second and wiped when done.  When
    stderr is a file or a pipe (``vinerow sim 2> log.txt``, CI): plain ASCII,
    redrawn at most every 15 s and left as one final line, so a log gets a
    handful of carriage returns instead of thousands.
    """
    from tqdm import tqdm

    tty = sys.stderr.isatty()
    interval = 0.5 if tty else 15.0
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, disable=not enabled, leave=not tty,
                mininterval=interval, maxinterval=max(interval, 10.0), ascii=None if tty else True,
                dynamic_ncols=tty, ncols=None if tty else 80, **kwargs)


def check_choice(value: str | None, known: Iterable[str], what: str, flag: str) -> None:
    """Refuse an unknown name before any work starts (one line listing the known names)."""
    names = tuple(known)
    if value is not None and value not in names:
        raise InputError(f"{flag}: unknown {what} {value!r}; known: {', '.join(names)}")


# argparse takes "-0.5" for a number but "-1e-1" for an option name; a plain decimal with an exponent is a number too.
_NEGATIVE_NUMBER = re.compile(r"^-(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?$")


def accept_negative_numbers(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Let option values such as ``--crop-y -1e-1 0.3`` be numbers, not unknown option names."""
    parser._negative_number_matcher = _NEGATIVE_NUMBER  # type: ignore[attr-defined]  # argparse's own hook
    return parser


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are ONE line on stderr (exit status 2), pointing to --help."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def warn_speed_above_limit(command: str, speed_mps: float | None) -> None:
    """One warning line on stderr when ``--speed`` is above what the vehicle layer lets the robot drive.

    The arbiter clamps every command to ``ArbiterConfig.max_speed_mps`` (1 m/s by default), so a run
    asked to go faster silently drives at the limit; the user is told instead.
    """
    if speed_mps is None:
        return
    from vinerow.vehicle.arbiter import ArbiterConfig

    limit = ArbiterConfig().max_speed_mps
    if speed_mps > limit:
        print(f"vinerow {command}: warning: --speed {speed_mps:g} m/s is above the robot's top speed "
              f"{limit:g} m/s (vehicle.arbiter.ArbiterConfig.max_speed_mps); it will drive at most {limit:g} m/s",
              file=sys.stderr)
