"""``python -m vinerow``: the same as the ``vinerow`` command."""

from vinerow.cli import entry_point

entry_point()
