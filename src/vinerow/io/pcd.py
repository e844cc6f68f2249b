"""Read and write PCD files (ascii, binary, binary_compressed) with ``pypcd4``.

:func:`read_pcd` returns the x, y, z fields as float32: ``(H, W, 3)`` for an
organized cloud (``HEIGHT > 1``, as a RealSense frame), ``(N, 3)``
otherwise; NaN points are kept (the plane fit skips them).  Every other
field (``rgb``, ``rgba``, normals, intensity) is ignored.

pypcd4 trusts the header; this module checks it against the data first, so
that a bad file gives one clear typed error instead of a wrong cloud:

- :class:`~vinerow.errors.PcdFormatError`: empty file, no ``DATA`` line,
  garbled header, unknown encoding, ``WIDTH x HEIGHT != POINTS``, data
  shorter or longer than the header says (truncated file, header lying
  about the point count), corrupt compressed block, unparsable ascii;
- :class:`~vinerow.errors.InvalidCloud`: no ``x``, ``y``, ``z`` fields.
"""

from __future__ import annotations

import io
import struct
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray
from pypcd4.pypcd4 import Encoding, MetaData, PointCloud, _parse_pc_data

from vinerow.errors import InvalidCloud, PcdFormatError

Float32Array = NDArray[np.float32]

_MAX_HEADER_BYTES = 1 << 16
_ENCODINGS = {"ascii": Encoding.ASCII, "binary": Encoding.BINARY, "binary_compressed": Encoding.BINARY_COMPRESSED}


def _split_header(data: bytes, name: str) -> tuple[list[str], bytes]:
    """Header lines (without comments) up to and including ``DATA``, and the bytes after it."""
    lines: list[str] = []
    pos = 0
    while pos < min(len(data), _MAX_HEADER_BYTES):
        end = data.find(b"\n", pos)
        if end < 0:
            end = len(data)
        raw = data[pos:end]
        pos = end + 1
        try:
            line = raw.decode("ascii").strip()
        except UnicodeDecodeError:
            raise PcdFormatError(f"{name}: garbled PCD header (non-text bytes before the DATA line)") from None
        if not line or line.startswith("#"):
            continue
        lines.append(line)
        if line.split()[0].upper() == "DATA":
            return lines, data[pos:] if pos <= len(data) else b""
    raise PcdFormatError(f"{name}: no DATA line: not a PCD file, or its header is truncated")


def _parse_header(lines: list[str], name: str) -> MetaData:
    keys = [line.split()[0].upper() for line in lines]
    for required in ("FIELDS", "SIZE", "TYPE", "WIDTH", "POINTS", "DATA"):
        if required not in keys:
            raise PcdFormatError(f"{name}: PCD header has no {required} line")
    encoding = lines[keys.index("DATA")].split()
    if len(encoding) < 2 or encoding[1].lower() not in _ENCODINGS:
        got = encoding[1] if len(encoding) > 1 else ""
        raise PcdFormatError(f"{name}: unknown PCD DATA encoding {got!r} (ascii, binary, binary_compressed)")
    if "COUNT" not in keys:  # optional in PCD 0.6: one value per field
        n_fields = len(lines[keys.index("FIELDS")].split()) - 1
        lines = [*lines[:-1], "COUNT " + " ".join(["1"] * n_fields), lines[-1]]
    try:
        meta = MetaData.parse_header(lines)
    except Exception as exc:  # pydantic validation or int() of a garbled number
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise PcdFormatError(f"{name}: invalid PCD header ({first})") from None
    n = len(meta.fields)
    if not (len(meta.size) == len(meta.type) == len(meta.count) == n):
        raise PcdFormatError(
            f"{name}: PCD header lists {n} fields but {len(meta.size)} sizes, {len(meta.type)} types "
            f"and {len(meta.count)} counts"
        )
    try:
        meta.build_dtype()
    except KeyError:
        pairs = list(zip(meta.type, meta.size, strict=False))
        raise PcdFormatError(f"{name}: unsupported PCD field type/size {pairs}") from None
    if meta.width * meta.height != meta.points:
        raise PcdFormatError(
            f"{name}: PCD header lies about the point count: WIDTH {meta.width} x HEIGHT {meta.height} "
            f"= {meta.width * meta.height}, but POINTS {meta.points}"
        )
    return meta


def _check_body(meta: MetaData, body: bytes, name: str) -> None:
    itemsize = meta.build_dtype().itemsize
    expected = meta.points * itemsize
    if meta.data == Encoding.BINARY:
        if len(body) != expected:
            raise PcdFormatError(
                f"{name}: binary data holds {len(body)} bytes but the header promises {meta.points} points "
                f"x {itemsize} bytes = {expected} (truncated file, or the header lies about the point count)"
            )
    elif meta.data == Encoding.BINARY_COMPRESSED:
        if meta.points == 0:
            return
        if len(body) < 8:
            raise PcdFormatError(f"{name}: binary_compressed data is truncated (no size words)")
        compressed, uncompressed = struct.unpack("<II", body[:8])
        if uncompressed != expected:
            raise PcdFormatError(
                f"{name}: compressed block unpacks to {uncompressed} bytes but the header promises "
                f"{meta.points} points x {itemsize} bytes = {expected} (the header lies about the point count)"
            )
        if len(body) - 8 < compressed:
            raise PcdFormatError(
                f"{name}: binary_compressed data is truncated: {len(body) - 8} of {compressed} compressed bytes"
            )
    else:
        rows = [line for line in body.split(b"\n") if line.strip()]
        if len(rows) != meta.points:
            raise PcdFormatError(
                f"{name}: ascii data has {len(rows)} rows but the header says POINTS {meta.points} "
                "(truncated file, or the header lies about the point count)"
            )
        n_values = sum(meta.count)
        for i, row in enumerate(rows):
            if len(row.split()) != n_values:
                raise PcdFormatError(
                    f"{name}: ascii row {i + 1} has {len(row.split())} values, expected {n_values} "
                    "(truncated or garbled file)"
                )


def parse_pcd(data: bytes, name: str = "<bytes>") -> Float32Array:
    """Decode PCD file contents; see :func:`read_pcd`."""
    if not data:
        raise PcdFormatError(f"{name}: empty file")
    lines, body = _split_header(data, name)
    meta = _parse_header(lines, name)
    missing = [f for f in ("x", "y", "z") if f not in meta.fields]
    if missing:
        raise InvalidCloud(f"{name}: PCD has no {'/'.join(missing)} field (fields: {' '.join(meta.fields)})")
    for f in ("x", "y", "z"):
        if meta.count[meta.fields.index(f)] != 1:
            raise InvalidCloud(f"{name}: PCD field {f} has COUNT {meta.count[meta.fields.index(f)]}, expected 1")
    _check_body(meta, body, name)
    header_len = len(data) - len(body)
    if meta.points == 0:
        cloud: Float32Array = np.empty((0, 3), dtype=np.float32)
        return cloud
    try:
        fp = io.BytesIO(data[header_len:])
        pc = PointCloud(meta, _parse_body(fp, meta))
        records = pc.pc_data
    except PcdFormatError:
        raise
    except Exception as exc:
        raise PcdFormatError(f"{name}: garbled PCD data ({type(exc).__name__}: {exc})") from None
    records = np.atleast_1d(records)
    if records.shape[0] != meta.points:
        raise PcdFormatError(f"{name}: PCD data has {records.shape[0]} points, header says {meta.points}")
    out = np.empty((meta.points, 3), dtype=np.float32)
    for j, f in enumerate(("x", "y", "z")):
        out[:, j] = records[f]
    if meta.height > 1:
        return out.reshape(meta.height, meta.width, 3)
    return out


def _parse_body(fp: io.BytesIO, meta: MetaData) -> NDArray[np.void]:
    """The records after the header, with pypcd4's decoder (ascii through numpy, lzf for compressed)."""
    records: NDArray[np.void] = _parse_pc_data(cast(Any, fp), meta)
    return records


def read_pcd(path: str | Path) -> Float32Array:
    """The x, y, z of a PCD file as float32: ``(H, W, 3)`` if organized (HEIGHT > 1), else ``(N, 3)``.

    Raises :class:`~vinerow.errors.PcdFormatError` for an unreadable,
    truncated or inconsistent file and :class:`~vinerow.errors.InvalidCloud`
    when it has no x/y/z fields.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise PcdFormatError(f"{p}: cannot read ({exc.strerror or exc})") from None
    return parse_pcd(data, str(p))


def write_pcd(path: str | Path, points: NDArray[np.floating], encoding: str = "binary") -> None:
    """Write a cloud ``(H, W, 3)`` (organized, kept as WIDTH W, HEIGHT H) or ``(N, 3)`` as float32 x y z.

    ``encoding`` is ``"ascii"``, ``"binary"`` or ``"binary_compressed"``.
    """
    if encoding not in _ENCODINGS:
        raise PcdFormatError(f"unknown PCD encoding {encoding!r} (ascii, binary, binary_compressed)")
    arr = np.asarray(points)
    if arr.ndim not in (2, 3) or arr.shape[-1] != 3:
        raise InvalidCloud(f"point cloud must have shape (H, W, 3) or (N, 3), got {arr.shape}")
    height, width = (arr.shape[0], arr.shape[1]) if arr.ndim == 3 else (1, arr.shape[0])
    rows = np.ascontiguousarray(arr.reshape(-1, 3), dtype=np.float32)
    meta = MetaData(
        fields=("x", "y", "z"),
        size=(4, 4, 4),
        type=("F", "F", "F"),
        count=(1, 1, 1),
        points=rows.shape[0],
        width=width,
        height=height,
        data=_ENCODINGS[encoding],
    )
    records = np.rec.fromarrays((rows[:, 0], rows[:, 1], rows[:, 2]), dtype=meta.build_dtype())
    PointCloud(meta, records).save(Path(path), encoding=_ENCODINGS[encoding])
