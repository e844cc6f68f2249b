"""Bounded reads of input files: the one place that opens a user's file for reading whole.

A loader must not read a character device without end (``vinerow plane /dev/zero``) or
allocate for a file larger than its documented limit (docs/reliability.md): only a regular
file of at most ``max_bytes`` is read, and every refusal is one line in the caller's error
class that names the file and the limit.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from vinerow.errors import VinerowError


def read_regular_file(path: str | Path, max_bytes: int, what: str, error: type[VinerowError]) -> bytes:
    """The bytes of the regular file ``path`` (a ``what``: "PCD file", "world file", ...), at most ``max_bytes``."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            info = os.fstat(fh.fileno())
            if not stat.S_ISREG(info.st_mode):
                raise error(f"cannot read {what} {p}: not a regular file (a device, FIFO or folder)")
            if info.st_size > max_bytes:
                raise error(f"{what} {p}: {info.st_size} bytes, over the size limit of {max_bytes} bytes")
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"cannot read {what} {p}: {exc.strerror or exc}") from None
    if len(data) > max_bytes:  # the file grew while it was read
        raise error(f"{what} {p}: over the size limit of {max_bytes} bytes")
    return data
