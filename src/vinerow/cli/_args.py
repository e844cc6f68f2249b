"""The argument boilerplate the subcommand modules share."""

from __future__ import annotations

import argparse
from typing import Any


def add_command(subparsers: Any, name: str, summary: str, description: str, epilog: str) -> argparse.ArgumentParser:
    """The parser of subcommand ``name``: ``summary`` in ``vinerow --help``, description and epilog shown as written.

    ``subparsers`` is what ``add_subparsers`` returned (typed ``Any``: argparse keeps its action class private).
    """
    parser: argparse.ArgumentParser = subparsers.add_parser(
        name,
        help=summary,
        description=description,
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    return parser
