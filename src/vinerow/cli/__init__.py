"""The ``vinerow`` command line: one module per subcommand, each a thin edge.

A subcommand module defines ``register(subparsers)`` which adds its parser
and sets ``func`` to a function ``(args) -> int``.  All work happens in the
library; the command only parses arguments, calls it, and prints.  Any
:class:`~vinerow.errors.VinerowError` becomes one line on stderr and exit
status 2; nothing prints a traceback for bad input.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from vinerow import __version__
from vinerow.errors import VinerowError

# Subcommand modules in the order --help lists them.
COMMANDS = ("sim", "plane", "replay", "odom", "terra", "compare", "teleop", "ros")

EXIT_OK = 0
EXIT_FAILURE = 1  # the command ran but its result is a failure (e.g. a collision in sim)
EXIT_BAD_INPUT = 2  # a VinerowError: bad input, bad arguments, impossible request


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="vinerow",
        description="Autonomous vineyard row following: plane detection, filters, controllers, "
        "a 4WS robot simulator, wheel-soil model, ROS 1 nodes and bag replay.",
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


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        return int(args.func(args))
    except VinerowError as exc:
        print(f"vinerow {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"vinerow {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return EXIT_OK


def entry_point() -> None:
    """Console-script entry: ``sys.exit(main())``."""
    sys.exit(main())
