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

Start-up is lazy: :func:`main` imports only the module of the command it runs
(``vinerow --help`` lists the commands from :data:`SUMMARIES` and imports none).
A command module keeps numba, scipy and matplotlib (and the simulator) out of
its top-level imports and ``register``, as ``sim`` and ``terra`` do, so that
``vinerow CMD --help`` stays well under a second (tests/cli/test_cli_startup.py).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Iterable, Sequence
from typing import Any

from vinerow.cli._common import OneLineParser
from vinerow.errors import VinerowError

__all__ = ["COMMANDS", "EXIT_BAD_INPUT", "EXIT_FAILURE", "EXIT_OK", "build_parser", "entry_point", "main"]

# Subcommand modules in the order --help lists them.
COMMANDS = ("sim", "plane", "replay", "odom", "terra", "compare", "sweep", "teleop", "ros")
# The line `vinerow --help` shows for each, without importing its module (each module registers the same line:
# tests/cli/test_cli_docs.py checks).
SUMMARIES = {
    "sim": "closed-loop simulation of the row follower in a virtual vineyard",
    "plane": "fit the vine-wall plane of PCD frames (RANSAC + least-squares refit)",
    "replay": "run the pipeline over a recorded ROS 1/ROS 2 bag",
    "odom": "wheel odometry from an encoder CSV log",
    "terra": "wheel-soil model: sinkage, drawbar pull and torque of a rigid wheel",
    "compare": "compare controllers and filters on a suite of simulated scenarios",
    "sweep": "run a grid or random draw of simulations on Dask (local or a cluster), resumable",
    "teleop": "drive the simulated robot with a gamepad",
    "ros": "run the ROS 1 nodes (plane, motion, joy, gamepad, odom, sim, up, urdf)",
}

EXIT_OK = 0
EXIT_FAILURE = 1  # the command ran but its result is a failure (e.g. a collision in sim)
EXIT_BAD_INPUT = 2  # a VinerowError: bad input, bad arguments, impossible request


class _VersionAction(argparse.Action):
    """``--version``: the version is looked up only when asked (importlib.metadata is slow to import)."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help="show program's version number and exit", **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        from vinerow._runtime import package_version

        print(f"vinerow {package_version()}")
        parser.exit()


def build_parser(commands: Iterable[str] | None = None) -> argparse.ArgumentParser:
    """The ``vinerow`` parser; ``commands`` (default: all) get their module imported and their options.

    The other commands get a placeholder with their :data:`SUMMARIES` line, so
    the top-level help lists every command while only the one that runs is loaded.
    """
    full = set(COMMANDS if commands is None else commands)
    parser = OneLineParser(
        prog="vinerow",
        description="Autonomous vineyard row following: plane detection, filters, controllers, "
        "a 4WS robot simulator, wheel-soil model, ROS 1 nodes and bag replay.",
        epilog="Run 'vinerow COMMAND --help' for a command's options and examples; docs/cli.md describes them all.\n"
        "Exit status: 0 success, 1 the command ran but failed (e.g. a collision in sim, a write error), "
        "2 bad input, 130 interrupted.",
    )
    parser.add_argument("--version", action=_VersionAction)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        if name not in full:
            sub.add_parser(name, help=SUMMARIES[name], add_help=False)
            continue
        try:
            module = importlib.import_module(f"vinerow.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"vinerow.cli.{name}":  # not a missing dependency inside it: a broken install
                raise ImportError(f"vinerow: the command module vinerow.cli.{name} is missing") from exc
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


def _command_in(argv: Sequence[str]) -> list[str]:
    """The command named in ``argv`` (the first word that is not an option: ``vinerow`` has no option taking a
    value), as a list for :func:`build_parser`; empty when there is none."""
    word = next((a for a in argv if not a.startswith("-")), None)
    return [word] if word in COMMANDS else []


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_command_in(argv))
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
