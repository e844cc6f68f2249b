"""Point clouds from recorded ROS 1 and ROS 2 bags, without ROS installed.

Reads ROS 1 ``.bag`` files and ROS 2 bags (a folder with ``metadata.yaml``,
or a single ``.db3`` or ``.mcap`` storage file) with the ``rosbags`` library
and decodes their sensor_msgs/PointCloud2 messages with
:mod:`vinerow.io.pointcloud`.  Each storage format is one entry of
:data:`STORAGES` (how to detect, open, salvage, decode and write it), as
rosbags keeps its readers in ``STORAGE_PLUGINS``: a new format is a new entry.

Damaged recordings are common on a field robot (the battery dies while
``rosbag record`` runs, leaving an unindexed ``.bag.active``).  When the
index or summary of a ROS 1 bag or an MCAP file is missing, the reader falls
back to a sequential scan of the records that are complete; a sqlite3 bag
is read until the database stops answering.  Frames that cannot be read or
decoded are yielded as skipped frames with a reason, so a replay counts them
instead of stopping.  Only a bag that yields nothing at all, a missing topic
or a topic of the wrong type raises :class:`~vinerow.errors.BagError`.
"""

from __future__ import annotations

import bz2
import contextlib
import dataclasses
import struct
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from vinerow.config import CAMERA_FRAME
from vinerow.errors import BagError, InvalidCloud
from vinerow.io.pointcloud import Float32Array, decode_pointcloud2, encode_xyz

POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
DEFAULT_TOPIC = "/LatCam/depth/color/points"  # B.3 line 47: the plane node's input
Storage = Literal["ros1", "sqlite3", "mcap"]

_ROS1_MAGIC = b"#ROSBAG V2.0\n"
_MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class CloudFrame:
    """One PointCloud2 message of a bag: decoded points, or the reason it was skipped."""

    index: int  # position among the topic's messages, in bag order
    stamp_s: float  # header stamp (bag receive time when the header stamp is zero)
    bag_time_s: float  # time the recorder received it
    points: Float32Array | None  # (H, W, 3) or (N, 3) float32; None when skipped
    frame_id: str = ""
    skipped: str | None = None  # why the frame could not be used


@dataclass
class BagReport:
    """What reading a bag found, filled in while :func:`read_clouds` iterates."""

    path: Path
    storage: Storage
    topic: str
    expected: int | None = None  # messages the index/metadata announces (None when unknown)
    read: int = 0  # frames decoded
    skipped: int = 0  # frames yielded as skipped + messages announced but never reached
    warnings: list[str] = field(default_factory=list)
    salvaged: bool = False  # index/summary missing: records scanned sequentially

    def warn(self, text: str) -> None:
        if len(self.warnings) < 50:
            self.warnings.append(text)


@dataclass(frozen=True)
class _Raw:
    topic: str
    msgtype: str
    time_ns: int
    data: bytes | memoryview
    msgdef: str = ""


_Item = tuple[int, str, str, Any]  # (time_ns, topic, msgtype, message) of a bag being written


# --- helpers ----------------------------------------------------------------


def _normalize(msgtype: str) -> str:
    parts = msgtype.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else msgtype


def _stamp_s(msg: Any, bag_time_s: float) -> float:
    try:
        stamp = msg.header.stamp
        t = float(stamp.sec) + 1e-9 * float(stamp.nanosec)
    except AttributeError:
        return bag_time_s
    return t if t > 0 else bag_time_s


def _frame_id(msg: Any) -> str:
    try:
        return str(msg.header.frame_id)
    except AttributeError:
        return ""


# --- chunk decompression (shared by the sequential scanners) --------------------


def _lz4(data: bytes) -> bytes:
    from lz4.frame import decompress  # type: ignore[import-untyped]  # rosbags' own dependency

    out: bytes = decompress(data)
    return out


def _zstd(data: bytes) -> bytes:
    from backports import zstd  # rosbags' own dependency on Python < 3.14

    out: bytes = zstd.decompress(data)
    return out


def _uncompressed(data: bytes) -> bytes:
    return data


# chunk compression names: ROS 1 says "none", "bz2", "lz4"; MCAP "", "zstd", "lz4"
_DECOMPRESSORS: dict[str, Callable[[bytes], bytes]] = {
    "none": _uncompressed,
    "": _uncompressed,
    "bz2": bz2.decompress,
    "lz4": _lz4,
    "zstd": _zstd,
}


def _decompress_chunk(compression: str, data: bytes, report: BagReport) -> bytes | None:
    """The records of a chunk, or None (with a warning) for an unknown compression or a damaged chunk."""
    decompress = _DECOMPRESSORS.get(compression)
    if decompress is None:
        report.warn(f"chunk with unknown compression {compression!r} skipped")
        return None
    try:
        return decompress(data)
    except Exception as exc:  # a damaged chunk: skip it, keep scanning
        report.warn(f"damaged {compression} chunk skipped: {exc}")
        return None


# --- sequential salvage scanners (no index needed) ----------------------------


def _ros1_fields(header: bytes) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    pos = 0
    while pos + 4 <= len(header):
        (n,) = struct.unpack_from("<I", header, pos)
        pos += 4
        item = header[pos : pos + n]
        pos += n
        key, sep, value = item.partition(b"=")
        if sep:
            out[key.decode("ascii", "replace")] = value
    return out


def _ros1_records(buf: bytes, start: int) -> Iterator[tuple[dict[str, bytes], bytes, bool]]:
    """``(header fields, data, complete)`` of each record; the last one may be cut short."""
    pos = start
    while pos + 4 <= len(buf):
        (hlen,) = struct.unpack_from("<I", buf, pos)
        if pos + 4 + hlen + 4 > len(buf):
            return
        header = buf[pos + 4 : pos + 4 + hlen]
        (dlen,) = struct.unpack_from("<I", buf, pos + 4 + hlen)
        dstart = pos + 8 + hlen
        if dstart + dlen > len(buf):
            yield _ros1_fields(header), buf[dstart:], False  # truncated record
            return
        yield _ros1_fields(header), buf[dstart : dstart + dlen], True
        pos = dstart + dlen


def _scan_ros1(path: Path, report: BagReport) -> Iterator[_Raw]:
    """Yield the complete message records of a ROS 1 bag in file order (unindexed or truncated bags)."""
    buf = path.read_bytes()
    if not buf.startswith(_ROS1_MAGIC):
        raise BagError(f"{path}: not a ROS 1 bag (no '#ROSBAG V2.0' magic)")
    conns: dict[int, tuple[str, str, str]] = {}

    def walk(data: bytes, start: int) -> Iterator[_Raw]:
        for fields, body, complete in _ros1_records(data, start):
            op = fields.get("op", b"\x00")[0]
            if not complete and not (op == 0x05 and fields.get("compression", b"none") == b"none"):
                report.warn("last record cut short: ignored")
                return
            if op == 0x07:  # connection
                cid = struct.unpack("<I", fields["conn"])[0]
                info = _ros1_fields(body)
                conns[cid] = (
                    fields.get("topic", b"").decode(),
                    info.get("type", b"").decode(),
                    info.get("message_definition", b"").decode(),
                )
            elif op == 0x02:  # message data
                cid = struct.unpack("<I", fields["conn"])[0]
                sec, nsec = struct.unpack("<II", fields["time"])
                if cid in conns:
                    topic, typ, msgdef = conns[cid]
                    yield _Raw(topic, _normalize(typ), sec * 1_000_000_000 + nsec, body, msgdef)
            elif op == 0x05:  # chunk
                inner = _decompress_chunk(fields.get("compression", b"none").decode(), body, report)
                if inner is not None:
                    yield from walk(inner, 0)

    yield from walk(buf, len(_ROS1_MAGIC))


def _mcap_str(buf: bytes, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    return buf[pos + 4 : pos + 4 + n].decode(), pos + 4 + n


def _scan_mcap(path: Path, report: BagReport) -> Iterator[_Raw]:
    """Yield the complete messages of an MCAP file in file order (missing footer or summary)."""
    buf = path.read_bytes()
    if not buf.startswith(_MCAP_MAGIC):
        raise BagError(f"{path}: not an MCAP file (bad magic)")
    schemas: dict[int, tuple[str, str]] = {}
    channels: dict[int, tuple[str, int]] = {}

    def walk(data: bytes, pos: int) -> Iterator[_Raw]:
        while pos + 9 <= len(data):
            op = data[pos]
            (n,) = struct.unpack_from("<Q", data, pos + 1)
            body_start = pos + 9
            body = data[body_start : body_start + n]
            pos = body_start + n
            if body_start + n > len(data) and op != 0x06:  # cut short: only a chunk can still give messages
                return
            if op == 0x03:  # schema
                (sid,) = struct.unpack_from("<H", body, 0)
                name, p = _mcap_str(body, 2)
                _enc, p = _mcap_str(body, p)
                (dlen,) = struct.unpack_from("<I", body, p)
                schemas[sid] = (name, body[p + 4 : p + 4 + dlen].decode())
            elif op == 0x04:  # channel
                cid, sid = struct.unpack_from("<HH", body, 0)
                topic, _ = _mcap_str(body, 4)
                channels[cid] = (topic, sid)
            elif op == 0x05:  # message
                cid, _seq, log_time, _pub = struct.unpack_from("<HIQQ", body, 0)
                if cid in channels:
                    topic, sid = channels[cid]
                    name, msgdef = schemas.get(sid, ("", ""))
                    yield _Raw(topic, _normalize(name), log_time, body[22:], msgdef)
            elif op == 0x06:  # chunk
                p = 8 + 8 + 8 + 4
                comp, p = _mcap_str(body, p)
                (rlen,) = struct.unpack_from("<Q", body, p)
                records = body[p + 8 : p + 8 + rlen]
                if comp != "" and len(records) < rlen:
                    return
                inner = _decompress_chunk(comp, records, report)
                if inner is not None:
                    yield from walk(inner, 0)
            elif op == 0x02:  # footer
                return

    # magic, then the header record
    yield from walk(buf, len(_MCAP_MAGIC))


# --- the storage table ----------------------------------------------------------


def _open_ros1(path: Path) -> Any:
    from rosbags.rosbag1 import Reader

    reader = Reader(path)
    reader.open()
    return reader


def _open_ros2(path: Path) -> Any:
    from rosbags.rosbag2 import Reader

    reader = Reader(path)
    reader.open()
    return reader


def _deserialize_ros1(typestore: Any, data: bytes, msgtype: str) -> Any:
    return typestore.deserialize_ros1(data, msgtype)


def _deserialize_cdr(typestore: Any, data: bytes, msgtype: str) -> Any:
    return typestore.deserialize_cdr(data, msgtype)


def _write_items(writer: Any, typestore: Any, items: list[_Item], serialize: Callable[[Any, str], Any]) -> None:
    """Write ``items`` through an open rosbags writer, one connection per topic."""
    conns: dict[str, Any] = {}
    for t_ns, tp, mt, m in items:
        if tp not in conns:
            conns[tp] = writer.add_connection(tp, mt, typestore=typestore)
        writer.write(conns[tp], t_ns, serialize(m, mt))


def _write_ros1(path: Path, typestore: Any, items: list[_Item]) -> None:
    from rosbags.rosbag1 import Writer

    with Writer(path) as writer:
        _write_items(writer, typestore, items, typestore.serialize_ros1)


def _ros2_writer(plugin: str) -> Callable[[Path, Any, list[_Item]], None]:
    """A writer of ROS 2 bag folders with the rosbags storage plugin ``plugin`` (``StoragePlugin`` member name)."""

    def write(path: Path, typestore: Any, items: list[_Item]) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        with Writer(path, version=9, storage_plugin=StoragePlugin[plugin]) as writer:
            _write_items(writer, typestore, items, typestore.serialize_cdr)

    return write


@dataclass(frozen=True)
class BagStorage:
    """One storage format of :data:`STORAGES`: how to detect, open, salvage, decode and write it."""

    name: Storage
    suffixes: tuple[str, ...]  # a file whose name ends so holds this storage
    folder_suffix: str | None  # a ROS 2 bag folder with files ending so holds it (None: no folder form)
    open_reader: Callable[[Path], Any]  # an opened rosbags reader; raises when the index or metadata is unreadable
    salvage: Callable[[Path, BagReport], Iterator[_Raw]] | None  # sequential scan of one file; None: not possible
    deserialize: Callable[[Any, bytes, str], Any]  # (typestore, serialized message, msgtype) -> message
    typestore: str  # the rosbags ``Stores`` member with the message definitions
    write: Callable[[Path, Any, list[_Item]], None]  # a new bag of (time_ns, topic, msgtype, message) items


# In detection order: a ROS 2 folder holding both kinds of files is read as MCAP.
STORAGES: dict[Storage, BagStorage] = {
    "ros1": BagStorage(
        "ros1", (".bag", ".bag.active"), None, _open_ros1, _scan_ros1, _deserialize_ros1, "ROS1_NOETIC", _write_ros1
    ),
    "mcap": BagStorage(
        "mcap", (".mcap",), ".mcap", _open_ros2, _scan_mcap, _deserialize_cdr, "ROS2_HUMBLE", _ros2_writer("MCAP")
    ),
    "sqlite3": BagStorage(
        "sqlite3", (".db3",), ".db3", _open_ros2, None, _deserialize_cdr, "ROS2_HUMBLE", _ros2_writer("SQLITE3")
    ),
}


def _format_of(path: Path) -> BagStorage:
    if path.is_dir():
        for fmt in STORAGES.values():
            if fmt.folder_suffix is not None and any(path.glob("*" + fmt.folder_suffix)):
                return fmt
        kinds = " or ".join(f.folder_suffix for f in STORAGES.values() if f.folder_suffix is not None)
        raise BagError(f"{path}: a folder without {kinds} files is not a ROS 2 bag")
    for fmt in STORAGES.values():
        if path.name.endswith(fmt.suffixes):
            return fmt
    known = ", ".join(s for f in STORAGES.values() for s in f.suffixes)
    raise BagError(f"{path}: unknown bag format (expected {known} or a ROS 2 bag folder)")


def storage_of(path: Path) -> Storage:
    """The storage kind of a bag path (by suffix or folder contents); raises :class:`BagError`."""
    return _format_of(path).name


def _typestore(fmt: BagStorage) -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores[fmt.typestore])


def _check_metadata(folder: Path) -> None:
    """Raise :class:`BagError` naming ``metadata.yaml`` when a ROS 2 bag folder's metadata cannot be read."""
    from ruamel.yaml import YAML  # rosbags' own dependency

    meta = folder / "metadata.yaml"
    try:
        data = YAML(typ="safe").load(meta.read_text())
    except OSError as exc:
        raise BagError(f"{meta}: cannot read the ROS 2 bag metadata ({exc.strerror or exc})") from None
    except Exception as exc:  # ruamel's YAMLError and its parser's errors
        problem = " ".join(str(exc).split())  # ruamel's messages span lines
        raise BagError(f"{meta}: the ROS 2 bag metadata is not valid YAML ({problem})") from None
    if not (isinstance(data, dict) and isinstance(data.get("rosbag2_bagfile_information"), dict)):
        raise BagError(f"{meta}: not a ROS 2 bag metadata file (no rosbag2_bagfile_information mapping)")


def _scan(path: Path, fmt: BagStorage, report: BagReport) -> Iterator[_Raw]:
    """The sequential scan of a bag file, or of each storage file of a ROS 2 bag folder in name order."""
    if fmt.salvage is None:
        raise BagError(f"{path}: a {fmt.name} bag cannot be scanned without its index")
    if path.is_file():
        yield from fmt.salvage(path, report)
        return
    for part in sorted(path.glob("*" + (fmt.folder_suffix or ""))):
        yield from fmt.salvage(part, report)


def _register_msgdef(typestore: Any, msgtype: str, msgdef: str) -> None:
    if msgtype in typestore.fielddefs or not msgdef:
        return
    from rosbags.typesys import get_types_from_msg

    # an unparsable definition leaves the type unknown; deserializing then says so per frame
    with contextlib.suppress(Exception):
        typestore.register(get_types_from_msg(msgdef, msgtype))


# --- public API ---------------------------------------------------------------


@dataclass(frozen=True)
class TopicInfo:
    topic: str
    msgtype: str
    count: int | None


def _open_indexed(path: Path, fmt: BagStorage, report: BagReport) -> Any:
    """An opened rosbags reader, or None when the bag has to be scanned sequentially (the report says why).

    Raises :class:`BagError` when neither works: a ROS 2 folder whose
    ``metadata.yaml`` is unreadable, or a storage that cannot be scanned.
    """
    try:
        return fmt.open_reader(path)
    except Exception as exc:
        if path.is_dir():
            _check_metadata(path)
        if fmt.salvage is None:
            raise BagError(f"{path}: cannot open the {fmt.name} bag: {exc}") from None
        report.salvaged = True
        report.warn(f"bag index unreadable ({exc}); scanning the complete records sequentially")
        return None


def _topics_of(reader: Any) -> list[TopicInfo]:
    out: dict[str, TopicInfo] = {}
    for conn in reader.connections:
        prev = out.get(conn.topic)
        count = (prev.count or 0) + conn.msgcount if prev else conn.msgcount
        out[conn.topic] = TopicInfo(conn.topic, _normalize(conn.msgtype), count)
    return list(out.values())


def bag_topics(path: Path | str) -> list[TopicInfo]:
    """Every topic of a bag with its message type and count (count None when the bag is unindexed)."""
    path = Path(path)
    fmt = _check_path(path)
    report = BagReport(path, fmt.name, "")
    reader = _open_indexed(path, fmt, report)
    if reader is None:
        return _salvage_topics(path, fmt, report)
    try:
        return _topics_of(reader)
    finally:
        reader.close()


def _salvage_topics(path: Path, fmt: BagStorage, report: BagReport) -> list[TopicInfo]:
    seen: dict[str, TopicInfo] = {}
    try:
        for raw in _scan(path, fmt, report):
            prev = seen.get(raw.topic)
            seen[raw.topic] = TopicInfo(raw.topic, raw.msgtype, (prev.count or 0) + 1 if prev else 1)
    except (struct.error, KeyError, UnicodeDecodeError) as exc:
        raise BagError(f"{path}: bag is corrupted and could not be scanned: {exc}") from None
    return list(seen.values())


def _check_path(path: Path) -> BagStorage:
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    fmt = _format_of(path)
    if path.is_file() and path.stat().st_size == 0:
        raise BagError(f"{path}: the bag file is empty")
    return fmt


def choose_topic(topics: list[TopicInfo], topic: str | None, path: Path) -> TopicInfo:
    """The PointCloud2 topic to replay: ``topic``, else the thesis camera topic, else the only cloud topic."""
    clouds = [t for t in topics if t.msgtype == POINTCLOUD2]
    listing = ", ".join(t.topic for t in clouds) or "none"
    if topic is not None:
        for t in topics:
            if t.topic == topic:
                if t.msgtype != POINTCLOUD2:
                    raise BagError(
                        f"{path}: topic {topic} holds {t.msgtype}, not {POINTCLOUD2}; PointCloud2 topics: {listing}"
                    )
                return t
        raise BagError(f"{path}: no topic {topic}; PointCloud2 topics in this bag: {listing}")
    if not clouds:
        every = ", ".join(f"{t.topic} ({t.msgtype})" for t in topics) or "none"
        raise BagError(f"{path}: no PointCloud2 topic in this bag (topics: {every})")
    for t in clouds:
        if t.topic == DEFAULT_TOPIC:
            return t
    if len(clouds) > 1:
        raise BagError(f"{path}: several PointCloud2 topics, choose one with --topic: {listing}")
    return clouds[0]


def open_clouds(
    path: Path | str, topic: str | None = None, *, organized: bool = True
) -> tuple[BagReport, Iterator[CloudFrame]]:
    """Open a bag and return ``(report, frames)``: the report fills in while the frames iterate.

    Raises :class:`BagError` at once for a missing file, an unknown format, a
    bag that cannot be opened or scanned at all (a ROS 2 folder with a garbled
    ``metadata.yaml`` among them), a missing topic (the message lists the
    PointCloud2 topics there are) or a topic that is not a PointCloud2.
    Frames that cannot be decoded, and frames whose size differs from the
    first frame's, are yielded with ``skipped`` set.
    """
    path = Path(path)
    fmt = _check_path(path)
    report = BagReport(path, fmt.name, topic or "")
    reader = _open_indexed(path, fmt, report)
    if reader is not None:
        try:
            chosen = choose_topic(_topics_of(reader), topic, path)
        except BagError:
            reader.close()
            raise
        report.topic = chosen.topic
        report.expected = chosen.count
        return report, _iter_indexed(reader, fmt, report, organized)
    topics = _salvage_topics(path, fmt, report)
    if not topics:
        raise BagError(f"{path}: bag is damaged and no complete message could be recovered")
    chosen = choose_topic(topics, topic, path)
    report.topic = chosen.topic
    return report, _iter_salvaged(path, fmt, report, organized)


def _iter_indexed(reader: Any, fmt: BagStorage, report: BagReport, organized: bool) -> Iterator[CloudFrame]:
    conns = [c for c in reader.connections if c.topic == report.topic]
    raws = (
        _Raw(c.topic, _normalize(c.msgtype), t, data, getattr(c, "msgdef", "") or "")
        for c, t, data in reader.messages(connections=conns)
    )
    try:
        yield from _decode_stream(raws, fmt, report, organized, conns)
    finally:
        reader.close()
    if report.expected is not None:
        missing = report.expected - report.read - report.skipped
        if missing > 0:
            report.skipped += missing
            report.warn(f"{missing} announced messages could not be read (bag truncated or corrupted)")


def _iter_salvaged(path: Path, fmt: BagStorage, report: BagReport, organized: bool) -> Iterator[CloudFrame]:
    raws = (r for r in _scan(path, fmt, report) if r.topic == report.topic)
    yield from _decode_stream(raws, fmt, report, organized, [])


def _decode_stream(
    raws: Iterable[_Raw], fmt: BagStorage, report: BagReport, organized: bool, conns: list[Any]
) -> Iterator[CloudFrame]:
    typestore = _typestore(fmt)
    index = 0
    first_size: tuple[int, int] | None = None
    for c in conns:
        msgdef = getattr(c, "msgdef", None)
        text = getattr(msgdef, "data", msgdef) if msgdef is not None else ""
        _register_msgdef(typestore, _normalize(c.msgtype), str(text or ""))
    it = iter(raws)
    while True:
        try:
            raw = next(it)
        except StopIteration:
            return
        except Exception as exc:  # storage died mid-way (truncated sqlite, damaged chunk)
            report.warn(f"reading stopped after {index} messages: {exc}")
            return
        bag_time_s = raw.time_ns * 1e-9
        try:
            msg = fmt.deserialize(typestore, bytes(raw.data), raw.msgtype)
        except Exception as exc:
            report.skipped += 1
            report.warn(f"frame {index}: cannot deserialize: {exc}")
            yield CloudFrame(index, bag_time_s, bag_time_s, None, skipped=f"cannot deserialize: {exc}")
            index += 1
            continue
        stamp_s = _stamp_s(msg, bag_time_s)
        size = (int(msg.height), int(msg.width))
        if first_size is None:
            first_size = size
        elif size != first_size:
            report.skipped += 1
            reason = f"cloud size {size[0]}x{size[1]} differs from the first frame's {first_size[0]}x{first_size[1]}"
            report.warn(f"frame {index}: {reason}")
            yield CloudFrame(index, stamp_s, bag_time_s, None, _frame_id(msg), skipped=reason)
            index += 1
            continue
        try:
            points = decode_pointcloud2(msg, organized=organized)
        except InvalidCloud as exc:
            report.skipped += 1
            report.warn(f"frame {index}: {exc}")
            yield CloudFrame(index, stamp_s, bag_time_s, None, _frame_id(msg), skipped=str(exc))
            index += 1
            continue
        report.read += 1
        yield CloudFrame(index, stamp_s, bag_time_s, points, _frame_id(msg))
        index += 1


def read_clouds(path: Path | str, topic: str | None = None, *, organized: bool = True) -> Iterator[CloudFrame]:
    """Iterate the PointCloud2 frames of a bag in bag order (see :func:`open_clouds`)."""
    _, frames = open_clouds(path, topic, organized=organized)
    return frames


# --- writing (tests, benchmarks, the simulator's recordings) ------------------------


def write_cloud_bag(
    path: Path | str,
    clouds: Iterable[tuple[float, Any]],
    *,
    topic: str = DEFAULT_TOPIC,
    frame_id: str = CAMERA_FRAME,
    storage: Storage | None = None,
    extra: dict[str, tuple[str, Iterable[tuple[float, Any]]]] | None = None,
) -> Path:
    """Write ``(stamp_s, points)`` pairs as sensor_msgs/PointCloud2 into a new bag.

    ``storage`` defaults from the suffix: ``.bag`` ROS 1, ``.mcap`` a ROS 2 bag
    folder with MCAP storage, anything else a ROS 2 bag folder with sqlite3.
    ``points`` may also be a ready rosbags PointCloud2 message (to write odd
    layouts).  ``extra`` maps more topics to ``(msgtype, [(stamp_s, msg)])``.
    Returns the path of the bag (for ROS 2: the folder).
    """
    path = Path(path)
    if storage is None:
        storage = "ros1" if path.suffix == ".bag" else "mcap" if path.suffix == ".mcap" else "sqlite3"
    if path.exists():
        raise BagError(f"{path} exists already; not overwriting")
    fmt = STORAGES[storage]
    ts = _typestore(fmt)
    PointCloud2 = ts.types[POINTCLOUD2]
    PointField = ts.types["sensor_msgs/msg/PointField"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    with_seq = "seq" in {f.name for f in dataclasses.fields(Header)}  # ROS 1 headers count their messages

    def header(seq: int, stamp_s: float) -> Any:
        sec = int(np.floor(stamp_s))
        nsec = round((stamp_s - sec) * 1e9)
        if nsec >= 1_000_000_000:
            sec, nsec = sec + 1, nsec - 1_000_000_000
        if with_seq:
            return Header(seq=seq, stamp=Time(sec=sec, nanosec=nsec), frame_id=frame_id)
        return Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=frame_id)

    def cloud_msg(seq: int, stamp_s: float, points: Any) -> Any:
        if hasattr(points, "fields"):
            return points
        enc = encode_xyz(points)
        fields = [PointField(name=f.name, offset=f.offset, datatype=f.datatype, count=f.count) for f in enc.fields]
        return PointCloud2(
            header=header(seq, stamp_s), height=enc.height, width=enc.width, fields=fields,
            is_bigendian=enc.is_bigendian, point_step=enc.point_step, row_step=enc.row_step,
            data=np.frombuffer(enc.data, dtype=np.uint8), is_dense=enc.is_dense,
        )

    items: list[_Item] = []
    for seq, (stamp_s, points) in enumerate(clouds):
        items.append((round(stamp_s * 1e9), topic, POINTCLOUD2, cloud_msg(seq, stamp_s, points)))
    for extra_topic, (msgtype, msgs) in (extra or {}).items():
        for stamp_s, m in msgs:
            items.append((round(stamp_s * 1e9), extra_topic, msgtype, m))
    items.sort(key=lambda it: it[0])
    fmt.write(path, ts, items)
    return path
