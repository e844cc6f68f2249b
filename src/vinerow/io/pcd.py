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
import math
import re
import struct
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray
from pypcd4.pypcd4 import Encoding, MetaData, PointCloud, _parse_pc_data

from vinerow.errors import InvalidCloud, PcdFormatError
from vinerow.files import read_regular_file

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


# Limits checked before anything is allocated (docs/reliability.md): a RealSense D435 frame is
# 640 x 480 = 307,200 points of 4 fields; PCL's largest stock descriptor (SHOT1344) has 1,353 values a point.
MAX_PCD_POINTS = 50_000_000
MAX_PCD_FIELDS = 256
MAX_PCD_VALUES_PER_POINT = 4096  # the sum of COUNT
MAX_PCD_DATA_BYTES = 2 << 30  # POINTS x bytes per point, uncompressed
MAX_PCD_FILE_BYTES = 4 << 30
_VERSIONS = (".5", "0.5", ".6", "0.6", ".7", "0.7")  # PCL writes 0.7 and reads the older ones
_SIZES = {"F": (4, 8), "U": (1, 2, 4, 8), "I": (1, 2, 4, 8)}
_WHOLE = re.compile(r"[0-9]+")
_REAL = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def _header_values(lines: list[str], name: str) -> dict[str, list[str]]:
    values: dict[str, list[str]] = {}
    for line in lines:
        key, *rest = line.split()
        key = key.upper()
        if key in values:
            raise PcdFormatError(f"{name}: invalid PCD header: {key} appears twice")
        values[key] = rest
    for required in ("FIELDS", "SIZE", "TYPE", "WIDTH", "POINTS", "DATA"):
        if required not in values:
            raise PcdFormatError(f"{name}: PCD header has no {required} line")
    return values


def _whole(values: dict[str, list[str]], key: str, name: str, default: int | None = None) -> list[int]:
    """The whole numbers of a header line; one line naming the key and the bad value otherwise."""
    if key not in values and default is not None:
        return [default]
    out = []
    for v in values[key]:
        if not _WHOLE.fullmatch(v) or len(v) > 18:
            raise PcdFormatError(f"{name}: invalid PCD header: {key} {v!r} is not a whole number >= 0")
        out.append(int(v))
    if not out:
        raise PcdFormatError(f"{name}: invalid PCD header: {key} has no value")
    return out


def _check_limit(value: int, limit: int, what: str, name: str) -> None:
    if value > limit:
        raise PcdFormatError(f"{name}: {what} {value} is over the limit of {limit} (vinerow.io.pcd)")


def _parse_header(lines: list[str], name: str) -> MetaData:
    """The header as pypcd4's MetaData, checked field by field (every error names the header key)."""
    values = _header_values(lines, name)
    encoding = values["DATA"]
    if not encoding or encoding[0].lower() not in _ENCODINGS:
        got = encoding[0] if encoding else ""
        raise PcdFormatError(f"{name}: unknown PCD DATA encoding {got!r} (ascii, binary, binary_compressed)")
    version = values.get("VERSION", ["0.7"])
    if len(version) != 1 or version[0] not in _VERSIONS:
        raise PcdFormatError(f"{name}: invalid PCD header: VERSION {' '.join(version)!r} is not a PCD version "
                             f"({', '.join(_VERSIONS)})")
    fields = values["FIELDS"]
    _check_limit(len(fields), MAX_PCD_FIELDS, "PCD FIELDS count", name)
    named = [f for f in fields if f != "_"]  # "_" is PCL's padding field, and may repeat
    dup = sorted({f for f in named if named.count(f) > 1})
    if dup:
        raise PcdFormatError(f"{name}: invalid PCD header: FIELDS names {', '.join(dup)} more than once")
    n = len(fields)
    size = _whole(values, "SIZE", name)
    types = [t.upper() for t in values["TYPE"]]
    count = _whole(values, "COUNT", name) if "COUNT" in values else [1] * n  # COUNT is optional (PCD 0.6)
    if not (len(size) == len(types) == len(count) == n):
        raise PcdFormatError(f"{name}: PCD header lists {n} fields but {len(size)} sizes, {len(types)} types "
                             f"and {len(count)} counts")
    for f, t, sz, c in zip(fields, types, size, count, strict=True):
        if t not in _SIZES:
            raise PcdFormatError(f"{name}: invalid PCD header: TYPE {t!r} of field {f} is not F, U or I")
        if sz not in _SIZES[t]:
            raise PcdFormatError(f"{name}: unsupported PCD field type/size {t}{sz} of field {f} "
                                 f"({t} takes SIZE {' or '.join(map(str, _SIZES[t]))})")
        if c < 1:
            raise PcdFormatError(f"{name}: invalid PCD header: COUNT {c} of field {f} must be >= 1")
    _check_limit(sum(count), MAX_PCD_VALUES_PER_POINT, "PCD values per point (the sum of COUNT)", name)
    (width,), (height,), (points,) = (_whole(values, k, name, d)[:1] for k, d in
                                      (("WIDTH", None), ("HEIGHT", 1), ("POINTS", None)))
    _check_limit(points, MAX_PCD_POINTS, "PCD POINTS", name)
    if width * height != points:
        raise PcdFormatError(
            f"{name}: PCD header lies about the point count: WIDTH {width} x HEIGHT {height} "
            f"= {width * height}, but POINTS {points}"
        )
    point_bytes = sum(sz * c for sz, c in zip(size, count, strict=True))
    _check_limit(points * point_bytes, MAX_PCD_DATA_BYTES, "PCD data size in bytes (POINTS x point size)", name)
    viewpoint = tuple(values.get("VIEWPOINT", ["0", "0", "0", "1", "0", "0", "0"]))
    if len(viewpoint) != 7 or not all(_REAL.fullmatch(v) and math.isfinite(float(v)) for v in viewpoint):
        raise PcdFormatError(f"{name}: invalid PCD header: VIEWPOINT {' '.join(viewpoint)!r} must be 7 finite "
                             "numbers (tx ty tz qw qx qy qz)")
    padded = tuple(f if f != "_" else f"_pad{i}" for i, f in enumerate(fields))
    return MetaData(fields=padded, size=tuple(size), type=tuple(types), count=tuple(count),  # type: ignore[arg-type]
                    points=points, width=width, height=height, version="0.7",
                    viewpoint=cast(Any, tuple(float(v) for v in viewpoint)), data=_ENCODINGS[encoding[0].lower()])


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
        pc = PointCloud(meta, _parse_body(fp, meta, name))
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


def _parse_body(fp: io.BytesIO, meta: MetaData, name: str = "<bytes>") -> NDArray[np.void]:
    """The records after the header: ascii and binary with pypcd4's decoder, binary_compressed here.

    pypcd4 hands a corrupt LZF block on as ``None`` (a TypeError further on); here it is one clear error.
    """
    if meta.data != Encoding.BINARY_COMPRESSED:
        records: NDArray[np.void] = _parse_pc_data(cast(Any, fp), meta)
        return records
    import lzf  # type: ignore[import-not-found]  # python-lzf, pypcd4's dependency, has no stubs

    dtype = meta.build_dtype()
    compressed, uncompressed = struct.unpack("<II", fp.read(8))
    try:
        block = lzf.decompress(fp.read(compressed), uncompressed)
    except ValueError:  # "error in compressed data"
        block = None
    if block is None or len(block) != uncompressed:
        raise PcdFormatError(f"{name}: corrupt binary_compressed data: the LZF block does not unpack to the "
                             f"{uncompressed} bytes its size word promises")
    out = np.zeros(meta.points, dtype=dtype)
    offset = 0
    for field in dtype.names or ():  # binary_compressed stores the data field by field
        dt = dtype[field]
        nbytes = dt.itemsize * meta.points
        out[field] = np.frombuffer(block[offset:offset + nbytes], dtype=dt)
        offset += nbytes
    return out


def read_pcd(path: str | Path) -> Float32Array:
    """The x, y, z of a PCD file as float32: ``(H, W, 3)`` if organized (HEIGHT > 1), else ``(N, 3)``.

    Only a regular file of at most :data:`MAX_PCD_FILE_BYTES` is read (a device such as /dev/zero
    or a FIFO is refused).  Raises :class:`~vinerow.errors.PcdFormatError` for an unreadable,
    truncated or inconsistent file and :class:`~vinerow.errors.InvalidCloud` when it has no
    x/y/z fields.
    """
    p = Path(path)
    data = read_regular_file(p, MAX_PCD_FILE_BYTES, "PCD file", PcdFormatError)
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
