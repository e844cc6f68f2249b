"""The ``vinerow`` command line: one module per subcommand, each a thin edge.

A subcommand module defines ``register(subparsers)`` which adds its parser
and sets ``func`` to a function ``(args) -> int``.  All work happens in the
library; the command only parses arguments, calls it, and prints.  Any
:class:`~vinerow.errors.VinerowError` becomes one line on stderr and exit
status 2; nothing prints a traceback for bad input.  Argument errors are one
line too (:class:`~vinerow.cli._common.OneLineParser`), a failed write to
stdout or a file (disk full, /dev/full) is one line and status 1, Ctrl-C is
one line and status 130, and a closed pipe (``vinerow ... | head -1``) ends
quietly with status 0.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from vinerow import __version__
from vinerow.cli._common import OneLineParser
from vinerow.errors import VinerowError

# Subcommand modules in the order --help lists them.
COMMANDS = ("sim", "plane", "replay", "odom", "terra", "compare", "sweep", "teleop", "ros")

EXIT_OK = 0
EXIT_FAILURE = 1  # the command ran but its result is a failure (e.g. a collision in sim)
EXIT_BAD_INPUT = 2  # a VinerowError: bad input, bad arguments, impossible request


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="vinerow",
        description="Autonomous vineyard row following: plane detection, filters, controllers, "
        "a 4WS robot simulator, wheel-soil model, ROS 1 nodes and bag replay.",
        epilog="Run 'vinerow COMMAND --help' for a command's options and examples; docs/cli.md describes them all.\n"
        "Exit status: 0 success, 1 the command ran but failed (e.g. a collision in sim, a write error), "
        "2 bad input, 130 interrupted.",
    )
    parser.add_argument("--version", action="version", version=f"vinerow {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"vinerow.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"vinerow.cli.{name}":
                continue  # subcommand not built yet
            raise
        module.register(sub)
    return parser


def _silence_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so the interpreter's final flush cannot fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass  # stdout is not a real file (pytest capture): nothing to flush


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        rc = int(args.func(args))
        sys.stdout.flush()  # a write error (disk full, closed pipe) surfaces here, not at interpreter exit
        return rc
    except VinerowError as exc:
        print(f"vinerow {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        lead = "\n" if sys.stderr.isatty() else ""  # past the terminal's echoed ^C
        print(f"{lead}vinerow {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_OK
    except OSError as exc:  # an input/output failed under us: disk full, /dev/full, a file vanished
        where = f": {exc.filename}" if exc.filename else ""
        print(f"vinerow {args.command}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        _silence_stdout()
        return EXIT_FAILURE


def entry_point() -> None:
    """Console-script entry: ``sys.exit(main())``."""
    sys.exit(main())
