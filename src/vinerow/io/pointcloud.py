"""sensor_msgs/PointCloud2 <-> numpy, without ROS.

One codec for every place a PointCloud2 appears: messages read from ROS 1 and
ROS 2 bags by ``rosbags`` (``data`` is a uint8 array) and live rospy messages
(``data`` is ``bytes``).  Both have the same attribute names, so the decoder
is duck-typed on ``height, width, fields (name, offset, datatype, count),
is_bigendian, point_step, row_step, data``.

Decoding reads ``x, y, z`` through their offsets and datatypes (any of the
eight PointField datatypes, either byte order) and ignores every other field
(``rgb``, ``intensity``, padding).  The result is float32, ``(H, W, 3)`` for
an organised cloud (``height > 1``) or ``(N, 3)``; invalid points stay NaN as
the RealSense driver writes them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from vinerow.errors import InvalidCloud

# sensor_msgs/PointField datatypes -> numpy type characters (byte order added per message)
POINTFIELD_DTYPES: dict[int, str] = {
    1: "i1",  # INT8
    2: "u1",  # UINT8
    3: "i2",  # INT16
    4: "u2",  # UINT16
    5: "i4",  # INT32
    6: "u4",  # UINT32
    7: "f4",  # FLOAT32
    8: "f8",  # FLOAT64
}
FLOAT32 = 7

Float32Array = NDArray[np.float32]


@numba.njit(cache=True, nogil=True)  # type: ignore[misc]
def _gather_words(words: NDArray[np.float32], ix: int, iy: int, iz: int, out: NDArray[np.float32]) -> None:
    """out[i] = words[i, (ix, iy, iz)]: 4x faster than numpy's strided copy for the RealSense layout."""
    for i in range(words.shape[0]):
        out[i, 0] = words[i, ix]
        out[i, 1] = words[i, iy]
        out[i, 2] = words[i, iz]


@dataclass(frozen=True)
class FieldSpec:
    """One sensor_msgs/PointField: name, byte offset in a point, datatype code, count."""

    name: str
    offset: int
    datatype: int
    count: int = 1


@dataclass(frozen=True)
class EncodedCloud:
    """The PointCloud2 fields of an encoded cloud (without the header)."""

    height: int
    width: int
    fields: tuple[FieldSpec, ...]
    is_bigendian: bool
    point_step: int
    row_step: int
    data: bytes
    is_dense: bool


def fields_of(msg: Any) -> tuple[FieldSpec, ...]:
    """The point fields of a PointCloud2-like message as :class:`FieldSpec`."""
    try:
        return tuple(
            FieldSpec(str(f.name), int(f.offset), int(f.datatype), int(getattr(f, "count", 1) or 1))
            for f in msg.fields
        )
    except (AttributeError, TypeError, ValueError) as exc:
        raise InvalidCloud(f"PointCloud2 fields are malformed: {exc}") from None


def _buffer(data: Any) -> NDArray[np.uint8]:
    if isinstance(data, np.ndarray):
        return np.ascontiguousarray(data).view(np.uint8).reshape(-1)
    if isinstance(data, (bytes, bytearray, memoryview)):
        return np.frombuffer(data, dtype=np.uint8)
    if isinstance(data, (list, tuple)):
        return np.asarray(data, dtype=np.uint8)
    raise InvalidCloud(f"PointCloud2 data has an unsupported type {type(data).__name__}")


def decode_xyz(
    data: Any,
    *,
    height: int,
    width: int,
    fields: Sequence[FieldSpec],
    point_step: int,
    row_step: int,
    is_bigendian: bool,
    organized: bool = True,
) -> Float32Array:
    """Decode the x, y, z fields of a PointCloud2 buffer into float32 points.

    Returns ``(height, width, 3)`` when ``organized`` and ``height > 1``,
    otherwise ``(height * width, 3)``.  Raises :class:`InvalidCloud` when a
    coordinate field is missing or unusable, when the steps are inconsistent
    with the fields, or when the buffer is shorter than the header says.
    """
    height, width, point_step, row_step = int(height), int(width), int(point_step), int(row_step)
    if height < 0 or width < 0:
        raise InvalidCloud(f"PointCloud2 size {height}x{width} is negative")
    by_name = {f.name: f for f in fields}
    missing = [n for n in "xyz" if n not in by_name]
    if missing:
        have = ", ".join(f.name for f in fields) or "none"
        raise InvalidCloud(f"PointCloud2 has no {'/'.join(missing)} field (fields: {have})")
    order = ">" if is_bigendian else "<"
    names, formats, offsets = [], [], []
    for n in "xyz":
        f = by_name[n]
        code = POINTFIELD_DTYPES.get(f.datatype)
        if code is None:
            raise InvalidCloud(f"PointCloud2 field {n!r} has unknown datatype {f.datatype}")
        if f.count < 1:
            raise InvalidCloud(f"PointCloud2 field {n!r} has count {f.count}")
        size = int(code[1])
        if f.offset < 0 or f.offset + size > point_step:
            raise InvalidCloud(
                f"PointCloud2 field {n!r} (offset {f.offset}, {size} bytes) does not fit point_step {point_step}"
            )
        names.append(n)
        formats.append(order + code)
        offsets.append(f.offset)
    n_points = height * width
    if n_points == 0:
        return np.empty((0, 0, 3) if organized and height > 1 else (0, 3), dtype=np.float32)
    if row_step < width * point_step:
        raise InvalidCloud(f"PointCloud2 row_step {row_step} < width {width} x point_step {point_step}")
    buf = _buffer(data)
    need = row_step * (height - 1) + width * point_step
    if buf.size < need:
        raise InvalidCloud(f"PointCloud2 data has {buf.size} bytes, the header needs {need} ({height}x{width} points)")
    if row_step != width * point_step:  # padded rows: drop the padding first
        rows = np.lib.stride_tricks.as_strided(buf, shape=(height, width * point_step), strides=(row_step, 1))
        buf = np.ascontiguousarray(rows).reshape(-1)
    else:
        buf = buf[: n_points * point_step]
    native_f32 = all(fmt == order + "f4" for fmt in formats) and (order == "<") == (np.little_endian)
    if native_f32 and all(o % 4 == 0 for o in offsets) and point_step % 4 == 0 and buf.ctypes.data % 4 == 0:
        # fast path (float32 fields, the RealSense layout): gather whole words, one pass
        words = buf.view(np.float32).reshape(n_points, point_step // 4)
        out = np.empty((n_points, 3), dtype=np.float32)
        _gather_words(words, offsets[0] // 4, offsets[1] // 4, offsets[2] // 4, out)
    else:
        dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": point_step})
        rec = buf.view(dtype)
        out = np.empty((n_points, 3), dtype=np.float32)
        for i, n in enumerate(names):
            out[:, i] = rec[n]
    if organized and height > 1:
        return out.reshape(height, width, 3)
    return out


def decode_pointcloud2(msg: Any, *, organized: bool = True) -> Float32Array:
    """Decode a PointCloud2-like message (rosbags or rospy) into float32 points; see :func:`decode_xyz`."""
    try:
        height, width = int(msg.height), int(msg.width)
        point_step, row_step = int(msg.point_step), int(msg.row_step)
        is_bigendian = bool(msg.is_bigendian)
        data = msg.data
    except (AttributeError, TypeError, ValueError) as exc:
        raise InvalidCloud(f"not a PointCloud2 message: {exc}") from None
    return decode_xyz(
        data,
        height=height,
        width=width,
        fields=fields_of(msg),
        point_step=point_step,
        row_step=row_step,
        is_bigendian=is_bigendian,
        organized=organized,
    )


def encode_xyz(points: Any, *, is_bigendian: bool = False) -> EncodedCloud:
    """Encode ``(N, 3)`` or ``(H, W, 3)`` points as float32 x, y, z (point_step 12, no padding)."""
    p = np.asarray(points)
    if p.ndim not in (2, 3) or p.shape[-1] != 3:
        raise InvalidCloud(f"points must have shape (N, 3) or (H, W, 3), got {p.shape}")
    if not np.issubdtype(p.dtype, np.number):
        raise InvalidCloud(f"points must be numeric, got dtype {p.dtype}")
    height, width = (p.shape[0], p.shape[1]) if p.ndim == 3 else (1, p.shape[0])
    dtype = np.dtype(">f4" if is_bigendian else "<f4")
    data = np.ascontiguousarray(p.reshape(-1, 3), dtype=dtype).tobytes()
    fields = tuple(FieldSpec(n, 4 * i, FLOAT32, 1) for i, n in enumerate("xyz"))
    dense = bool(np.all(np.isfinite(p)))
    return EncodedCloud(height, width, fields, is_bigendian, 12, 12 * width, data, dense)
