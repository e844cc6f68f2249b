"""PointCloud2 codec and bag reading: ROS 1, ROS 2 sqlite3 and MCAP bags written here by rosbags."""

from __future__ import annotations

import bz2
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from vinerow.errors import BagError, InvalidCloud
from vinerow.io.bags import (
    DEFAULT_TOPIC,
    POINTCLOUD2,
    bag_topics,
    open_clouds,
    read_clouds,
    storage_of,
    write_cloud_bag,
)
from vinerow.io.bags import STORAGES as BAG_STORAGES
from vinerow.io.pointcloud import FieldSpec, decode_pointcloud2, decode_xyz, encode_xyz

STORAGES = [("ros1", "run.bag"), ("sqlite3", "run_db3"), ("mcap", "run.mcap")]


def _frames(n: int, h: int = 6, w: int = 8, seed: int = 1) -> list[tuple[float, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [(1700000000.0 + i / 30.0, rng.normal(size=(h, w, 3)).astype(np.float32)) for i in range(n)]


def _storage_file(bag: Path) -> Path:
    """The single storage file of a bag (ROS 2 bags are folders)."""
    if bag.is_file():
        return bag
    (f,) = [p for p in bag.iterdir() if p.suffix in (".db3", ".mcap")]
    return f


# --- codec ------------------------------------------------------------------------


class _Msg:
    """A PointCloud2 look-alike (the codec is duck-typed)."""

    def __init__(self, **kw: object) -> None:
        self.__dict__.update(kw)


def _msg_from(points: np.ndarray, fields: list[FieldSpec], point_step: int, data: bytes, big: bool = False) -> _Msg:
    h, w = (points.shape[0], points.shape[1]) if points.ndim == 3 else (1, points.shape[0])
    return _Msg(height=h, width=w, fields=fields, is_bigendian=big, point_step=point_step,
                row_step=point_step * w, data=data)


@settings(max_examples=60, derandomize=True, deadline=None)
@given(arrays(np.float32, st.tuples(st.integers(1, 5), st.integers(1, 7), st.just(3)),
              elements=st.floats(-100, 100, width=32)), st.booleans())
def test_encode_decode_round_trip(points: np.ndarray, big: bool) -> None:
    enc = encode_xyz(points, is_bigendian=big)
    out = decode_xyz(enc.data, height=enc.height, width=enc.width, fields=enc.fields, point_step=enc.point_step,
                     row_step=enc.row_step, is_bigendian=big)
    expected = points if points.shape[0] > 1 else points.reshape(-1, 3)
    np.testing.assert_array_equal(out, expected)
    assert out.dtype == np.float32


def test_realsense_layout_with_rgb_and_padding_ignores_extra_fields() -> None:
    """x y z rgb at 0/4/8/16 with point_step 32 (RealSense-like): only x, y, z come out."""
    pts = np.arange(2 * 3 * 3, dtype=np.float32).reshape(2, 3, 3)
    rec = np.zeros((2, 3), dtype=np.dtype({"names": ["x", "y", "z", "rgb"], "formats": ["<f4"] * 4,
                                            "offsets": [0, 4, 8, 16], "itemsize": 32}))
    rec["x"], rec["y"], rec["z"], rec["rgb"] = pts[..., 0], pts[..., 1], pts[..., 2], 7.0
    fields = [FieldSpec("x", 0, 7), FieldSpec("y", 4, 7), FieldSpec("z", 8, 7), FieldSpec("rgb", 16, 7)]
    out = decode_pointcloud2(_msg_from(pts, fields, 32, rec.tobytes()))
    np.testing.assert_array_equal(out, pts)
    assert decode_pointcloud2(_msg_from(pts, fields, 32, rec.tobytes()), organized=False).shape == (6, 3)


def test_reordered_float64_big_endian_fields() -> None:
    pts = np.array([[1.5, -2.0, 3.25], [4.0, 5.0, -6.5]])
    rec = np.zeros(2, dtype=np.dtype({"names": ["z", "i", "x", "y"], "formats": [">f8", ">u2", ">f8", ">f8"],
                                      "offsets": [0, 8, 10, 18], "itemsize": 26}))
    rec["x"], rec["y"], rec["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
    fields = [FieldSpec("z", 0, 8), FieldSpec("intensity", 8, 4), FieldSpec("x", 10, 8), FieldSpec("y", 18, 8)]
    out = decode_pointcloud2(_msg_from(pts, fields, 26, rec.tobytes(), big=True))
    np.testing.assert_array_equal(out, pts.astype(np.float32))
    # the same bytes read as little-endian give other numbers: the flag is honoured
    wrong = decode_pointcloud2(_msg_from(pts, fields, 26, rec.tobytes(), big=False))
    assert not np.array_equal(wrong, out)


def test_integer_fields_and_padded_rows() -> None:
    pts = np.array([[[1, 2, 3], [4, 5, 6]], [[7, 8, 9], [10, 11, 12]]], dtype=np.int16)
    row = pts.reshape(2, -1).astype("<i2").tobytes()
    padded = b"".join(row[i * 12 : (i + 1) * 12] + b"\0\0\0\0" for i in range(2))
    fields = [FieldSpec(n, 2 * i, 3) for i, n in enumerate("xyz")]
    out = decode_xyz(padded, height=2, width=2, fields=fields, point_step=6, row_step=16, is_bigendian=False)
    np.testing.assert_array_equal(out, pts.astype(np.float32))


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"fields": [FieldSpec("x", 0, 7), FieldSpec("y", 4, 7)]}, "no z field"),
        ({"fields": [FieldSpec("x", 0, 7), FieldSpec("y", 4, 7), FieldSpec("z", 8, 9)]}, "unknown datatype"),
        ({"fields": [FieldSpec("x", 0, 7), FieldSpec("y", 4, 7), FieldSpec("z", 10, 7)]}, "does not fit"),
        ({"data": b"\0" * 20}, "needs"),
        ({"row_step": 4}, "row_step"),
        ({"height": -1}, "negative"),
        ({"data": "text"}, "unsupported type"),
    ],
)
def test_bad_clouds_raise_invalid_cloud(change: dict[str, object], match: str) -> None:
    enc = encode_xyz(np.ones((3, 3)))
    kw: dict[str, object] = {"height": 1, "width": 3, "fields": list(enc.fields), "is_bigendian": False,
                             "point_step": 12, "row_step": 36, "data": enc.data}
    kw.update(change)
    with pytest.raises(InvalidCloud, match=match):
        decode_pointcloud2(_Msg(**kw))


def test_empty_cloud_decodes_to_no_points_and_non_message_is_rejected() -> None:
    enc = encode_xyz(np.ones((0, 3)))
    out = decode_xyz(enc.data, height=1, width=0, fields=enc.fields, point_step=12, row_step=0, is_bigendian=False)
    assert out.shape == (0, 3)
    with pytest.raises(InvalidCloud):
        decode_pointcloud2(object())
    with pytest.raises(InvalidCloud):
        encode_xyz(np.ones((4, 2)))


# --- bags -------------------------------------------------------------------------


@pytest.mark.parametrize(("storage", "name"), STORAGES)
def test_round_trip_every_storage(tmp_path: Path, storage: str, name: str) -> None:
    frames = _frames(7)
    bag = write_cloud_bag(tmp_path / name, frames)
    assert storage_of(bag) == storage
    topics = bag_topics(bag)
    assert [(t.topic, t.msgtype, t.count) for t in topics] == [(DEFAULT_TOPIC, POINTCLOUD2, 7)]
    report, it = open_clouds(bag)
    got = list(it)
    assert [f.index for f in got] == list(range(7))
    for (stamp, pts), f in zip(frames, got, strict=True):
        assert f.stamp_s == pytest.approx(stamp, abs=1e-6)
        assert f.points is not None
        np.testing.assert_array_equal(f.points, pts)
        assert f.frame_id == "LatCam_depth_optical_frame"
    assert (report.read, report.skipped, report.expected) == (7, 0, 7)


def test_ros2_storage_file_alone_is_readable(tmp_path: Path) -> None:
    for name in ("solo.mcap", "solo_db3"):
        bag = write_cloud_bag(tmp_path / name, _frames(3))
        assert len(list(read_clouds(_storage_file(bag)))) == 3


@pytest.mark.parametrize(("storage", "name"), STORAGES)
def test_missing_topic_lists_the_pointcloud_topics(tmp_path: Path, storage: str, name: str) -> None:
    bag = write_cloud_bag(tmp_path / name, _frames(2), topic="/cam/points")
    with pytest.raises(BagError, match=r"no topic /nope; PointCloud2 topics in this bag: /cam/points"):
        open_clouds(bag, "/nope")
    # the only cloud topic is picked when none is named
    assert len(list(read_clouds(bag))) == 2


@pytest.mark.parametrize(("storage", "name"), STORAGES)
def test_wrong_message_type(tmp_path: Path, storage: str, name: str) -> None:
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if storage == "ros1" else Stores.ROS2_HUMBLE)
    String = ts.types["std_msgs/msg/String"]
    bag = write_cloud_bag(tmp_path / name, _frames(2),
                          extra={"/status": ("std_msgs/msg/String", [(1700000000.0, String(data="hi"))])})
    with pytest.raises(BagError, match=r"/status holds std_msgs/msg/String, not sensor_msgs/msg/PointCloud2"):
        open_clouds(bag, "/status")


def test_no_cloud_topic_and_several_cloud_topics(tmp_path: Path) -> None:
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    String = ts.types["std_msgs/msg/String"]
    only_text = tmp_path / "text.bag"
    write_cloud_bag(only_text, [], extra={"/s": ("std_msgs/msg/String", [(1.0, String(data="x"))])})
    with pytest.raises(BagError, match=r"no PointCloud2 topic in this bag \(topics: /s"):
        open_clouds(only_text)
    two = tmp_path / "two.bag"
    write_cloud_bag(two, _frames(1), topic="/a",
                    extra={"/b": (POINTCLOUD2, [(5.0, write_helper_msg(ts))])})
    with pytest.raises(BagError, match=r"several PointCloud2 topics, choose one with --topic: /a, /b|/b, /a"):
        open_clouds(two)
    assert len(list(read_clouds(two, "/b"))) == 1


def write_helper_msg(ts: object) -> object:
    """A minimal valid ROS 1 PointCloud2 (one point)."""
    types = ts.types  # type: ignore[attr-defined]
    enc = encode_xyz(np.zeros((1, 3)))
    pf = types["sensor_msgs/msg/PointField"]
    return types[POINTCLOUD2](
        header=types["std_msgs/msg/Header"](seq=0, stamp=types["builtin_interfaces/msg/Time"](sec=5, nanosec=0),
                                            frame_id="cam"),
        height=1, width=1, fields=[pf(name=f.name, offset=f.offset, datatype=f.datatype, count=1) for f in enc.fields],
        is_bigendian=False, point_step=12, row_step=12, data=np.frombuffer(enc.data, np.uint8), is_dense=True)


@pytest.mark.parametrize(("storage", "name"), [("ros1", "run.bag"), ("mcap", "run.mcap")])
def test_truncated_bag_keeps_the_complete_frames(tmp_path: Path, storage: str, name: str) -> None:
    bag = write_cloud_bag(tmp_path / name, _frames(10, 24, 32))
    data = _storage_file(bag).read_bytes()
    cut = tmp_path / ("cut" + _storage_file(bag).suffix)
    cut.write_bytes(data[: int(len(data) * 0.55)])
    report, it = open_clouds(cut)
    got = [f for f in it if f.points is not None]
    assert report.salvaged
    assert 3 <= len(got) <= 6
    assert report.read == len(got)
    assert [f.index for f in got] == list(range(len(got)))  # the first frames, in order
    assert any("scanning" in w for w in report.warnings)


def test_corrupted_sqlite_bag_reads_until_the_damage(tmp_path: Path) -> None:
    bag = write_cloud_bag(tmp_path / "run_db3", _frames(10, 48, 64))
    f = _storage_file(bag)
    data = bytearray(f.read_bytes())
    mid = len(data) // 2  # inside the message pages, away from the schema
    data[mid : mid + 5000] = b"\xff" * 5000
    f.write_bytes(bytes(data))
    report, it = open_clouds(bag)
    got = list(it)
    assert 0 < report.read < 10
    assert report.read + report.skipped == 10
    assert len(got) == report.read + sum(1 for g in got if g.skipped)


def test_truncated_sqlite_and_garbage_files_are_bag_errors(tmp_path: Path) -> None:
    bag = write_cloud_bag(tmp_path / "run_db3", _frames(4))
    f = _storage_file(bag)
    f.write_bytes(f.read_bytes()[:3000])
    with pytest.raises(BagError, match="cannot open the sqlite3 bag"):
        open_clouds(f)
    for name, content in [("junk.bag", b"hello world" * 100), ("junk.mcap", b"\x89MCAP0\r\n" + b"\0" * 10),
                          ("empty.bag", b"")]:
        p = tmp_path / name
        p.write_bytes(content)
        with pytest.raises(BagError):
            open_clouds(p)
    with pytest.raises(BagError, match="no such bag"):
        open_clouds(tmp_path / "missing.bag")
    (tmp_path / "x.txt").write_text("x")
    with pytest.raises(BagError, match="unknown bag format"):
        open_clouds(tmp_path / "x.txt")
    with pytest.raises(BagError, match="exists already"):
        write_cloud_bag(bag, _frames(1))


@pytest.mark.parametrize(("storage", "name"), STORAGES)
def test_size_change_and_bad_fields_are_skipped_and_counted(tmp_path: Path, storage: str, name: str) -> None:
    frames = _frames(3, 6, 8) + _frames(2, 4, 4, seed=2) + _frames(1, 6, 8, seed=3)
    bag = write_cloud_bag(tmp_path / name, [(1700000000.0 + i, p) for i, (_, p) in enumerate(frames)])
    report, it = open_clouds(bag)
    got = list(it)
    assert [f.skipped is None for f in got] == [True, True, True, False, False, True]
    assert "differs from the first frame's 6x8" in (got[3].skipped or "")
    assert (report.read, report.skipped) == (4, 2)
    assert sum("differs" in w for w in report.warnings) == 2


def test_frame_without_xyz_fields_is_skipped(tmp_path: Path) -> None:
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    good = write_helper_msg(ts)
    bad = write_helper_msg(ts)
    bad.fields = bad.fields[:2]  # type: ignore[attr-defined]
    bag = write_cloud_bag(tmp_path / "f.bag", [(1.0, good), (2.0, bad), (3.0, good)])
    report, it = open_clouds(bag)
    got = list(it)
    assert [g.skipped is None for g in got] == [True, False, True]
    assert "no z field" in (got[1].skipped or "")
    assert (report.read, report.skipped) == (2, 1)


def test_misaligned_buffer_and_fast_path_agree() -> None:
    pts = np.random.default_rng(4).normal(size=(5, 7, 3)).astype(np.float32)
    enc = encode_xyz(pts)
    raw = np.frombuffer(b"\0" + enc.data, dtype=np.uint8)[1:]  # data not 4-byte aligned: the generic path
    kw = {"height": 5, "width": 7, "fields": enc.fields, "point_step": 12, "row_step": 84, "is_bigendian": False}
    np.testing.assert_array_equal(decode_xyz(raw, **kw), decode_xyz(enc.data, **kw))  # type: ignore[arg-type]


def test_unclosed_rosbag_record_file_is_salvaged(tmp_path: Path) -> None:
    """``rosbag record`` killed hard leaves ``NAME.bag.active`` without an index."""
    bag = write_cloud_bag(tmp_path / "run.bag", _frames(8, 24, 32))
    active = tmp_path / "run_2026-12-13-21-00-00.bag.active"
    data = bag.read_bytes()
    active.write_bytes(data[: int(len(data) * 0.7)])
    assert storage_of(active) == "ros1"
    report, it = open_clouds(active)
    assert len([f for f in it if f.points is not None]) >= 4
    assert report.salvaged


# --- the storage table ------------------------------------------------------------


@pytest.mark.parametrize(("storage", "name"), STORAGES)
def test_every_storage_entry_detects_and_reads_its_own_bag(tmp_path: Path, storage: str, name: str) -> None:
    entry = BAG_STORAGES[storage]  # type: ignore[index]  # a str, not the Storage literal
    assert entry.name == storage
    bag = write_cloud_bag(tmp_path / name, _frames(3), storage=entry.name)
    assert storage_of(bag) == storage
    assert storage_of(_storage_file(bag)) == storage  # the storage file alone as well
    frames = list(read_clouds(_storage_file(bag)))
    assert [f.index for f in frames] == [0, 1, 2]
    assert all(f.points is not None and f.points.shape == (6, 8, 3) for f in frames)


def test_every_storage_file_suffix_is_detected_and_others_are_not(tmp_path: Path) -> None:
    for entry in BAG_STORAGES.values():
        for suffix in entry.suffixes:
            assert storage_of(tmp_path / f"x{suffix}") == entry.name
    for name in ("x.txt", "x.bag2", "x.db", "x"):
        with pytest.raises(BagError, match=r"unknown bag format \(expected .bag, .bag.active, .mcap, .db3 or a ROS 2"):
            storage_of(tmp_path / name)
    folder = tmp_path / "not_a_bag"
    folder.mkdir()
    (folder / "notes.txt").write_text("x")
    with pytest.raises(BagError, match=r"not_a_bag: a folder without .mcap or .db3 files is not a ROS 2 bag"):
        open_clouds(folder)


@pytest.mark.parametrize("name", ["run_db3", "run.mcap"])
@pytest.mark.parametrize(
    ("metadata", "match"),
    [
        ("rosbag2_bagfile_information: [garbled\n  : : :", "metadata.yaml: the ROS 2 bag metadata is not valid YAML"),
        ("just a string", "metadata.yaml: not a ROS 2 bag metadata file"),
        (None, "metadata.yaml: cannot read the ROS 2 bag metadata"),
    ],
)
def test_unreadable_ros2_metadata_is_a_bag_error_naming_the_file(
    tmp_path: Path, name: str, metadata: str | None, match: str
) -> None:
    bag = write_cloud_bag(tmp_path / name, _frames(2))
    if metadata is None:
        (bag / "metadata.yaml").unlink()
    else:
        (bag / "metadata.yaml").write_text(metadata)
    with pytest.raises(BagError, match=match):
        open_clouds(bag)
    with pytest.raises(BagError, match=match):
        bag_topics(bag)


def test_truncated_mcap_inside_a_bag_folder_is_salvaged(tmp_path: Path) -> None:
    bag = write_cloud_bag(tmp_path / "run.mcap", _frames(10, 24, 32))
    f = _storage_file(bag)
    f.write_bytes(f.read_bytes()[: int(f.stat().st_size * 0.55)])
    report, it = open_clouds(bag)
    got = [g for g in it if g.points is not None]
    assert report.salvaged
    assert 3 <= len(got) <= 6
    assert [t.count for t in bag_topics(bag)] == [len(got)]


def test_chunk_decompression_is_shared_and_reports_damage() -> None:
    from vinerow.io.bags import BagReport, _decompress_chunk

    report = BagReport(Path("x.bag"), "ros1", "")
    data = b"records" * 10
    assert _decompress_chunk("none", data, report) == data
    assert _decompress_chunk("", data, report) == data
    assert _decompress_chunk("bz2", bz2.compress(data), report) == data
    assert _decompress_chunk("bz2", b"not bz2", report) is None
    assert _decompress_chunk("brotli", data, report) is None
    assert report.warnings[0].startswith("damaged bz2 chunk skipped")
    assert report.warnings[1] == "chunk with unknown compression 'brotli' skipped"
