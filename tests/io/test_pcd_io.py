"""PCD reading and writing: the three encodings, extra fields ignored, organized shape, every bad file."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from vinerow.errors import InvalidCloud, PcdFormatError
from vinerow.io.pcd import parse_pcd, read_pcd, write_pcd

ENCODINGS = ["ascii", "binary", "binary_compressed"]


def header(fields="x y z", size="4 4 4", type_="F F F", count="1 1 1", width=3, height=1, points=None, data="ascii"):
    points = width * height if points is None else points
    return (
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
        f"FIELDS {fields}\nSIZE {size}\nTYPE {type_}\nCOUNT {count}\nWIDTH {width}\nHEIGHT {height}\n"
        f"VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {points}\nDATA {data}\n"
    ).encode()


def test_real_frames(shared_data: Path) -> None:
    table = read_pcd(shared_data / "table_scene_mug_stereo_textured.pcd")  # binary_compressed, x y z rgba
    assert table.shape == (480, 640, 3)
    assert table.dtype == np.float32
    finite = np.isfinite(table).all(axis=-1)
    assert 200_000 < finite.sum() < 307_200  # NaN where the stereo camera gave no depth
    assert np.isnan(table[~finite]).all()
    sac = read_pcd(shared_data / "sac_plane_test.pcd")  # ascii, with normals and curvature
    assert sac.shape == (3283, 3)
    np.testing.assert_allclose(sac[0], [1.068, 0.094720997, -0.016231], rtol=1e-6)


@pytest.mark.parametrize("encoding", ENCODINGS)
@pytest.mark.parametrize("shape", [(7, 3), (4, 5, 3), (1, 3)])
def test_round_trip(tmp_path: Path, encoding: str, shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(0)
    pts = rng.normal(size=shape).astype(np.float32)
    pts.reshape(-1, 3)[0] = np.nan
    path = tmp_path / "c.pcd"
    write_pcd(path, pts, encoding)
    back = read_pcd(path)
    assert back.shape == pts.shape
    if encoding == "ascii":
        np.testing.assert_allclose(back, pts, rtol=1e-7, atol=1e-9)
    else:
        np.testing.assert_array_equal(back, pts)


def test_empty_cloud_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "e.pcd"
    write_pcd(path, np.empty((0, 3), np.float32), "binary")
    assert read_pcd(path).shape == (0, 3)


def test_extra_fields_ignored_ascii() -> None:
    text = header("x y z rgb", "4 4 4 4", "F F F U", "1 1 1 1", width=2) + b"1 2 3 4278190080\n4 5 6 255\n"
    np.testing.assert_array_equal(parse_pcd(text), [[1, 2, 3], [4, 5, 6]])


def test_extra_fields_ignored_binary_any_order() -> None:
    dt = np.dtype([("rgba", "<u4"), ("z", "<f4"), ("y", "<f8"), ("x", "<f4")])
    rec = np.zeros(2, dt)
    rec["x"], rec["y"], rec["z"], rec["rgba"] = [1, 4], [2, 5], [3, 6], [7, 8]
    data = header("rgba z y x", "4 4 8 4", "U F F F", "1 1 1 1", width=2, data="binary") + rec.tobytes()
    out = parse_pcd(data)
    assert out.dtype == np.float32
    np.testing.assert_array_equal(out, [[1, 2, 3], [4, 5, 6]])


def test_organized_ascii() -> None:
    body = b"".join(f"{i} {i} {i}\n".encode() for i in range(6))
    out = parse_pcd(header(width=3, height=2) + body)
    assert out.shape == (2, 3, 3)
    assert out[1, 0, 0] == 3


def test_count_line_optional() -> None:
    text = b"VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3\n"
    np.testing.assert_array_equal(parse_pcd(text), [[1, 2, 3]])


# --- bad files ----------------------------------------------------------------------------------------


def test_empty_file(tmp_path: Path) -> None:
    path = tmp_path / "empty.pcd"
    path.write_bytes(b"")
    with pytest.raises(PcdFormatError, match="empty file"):
        read_pcd(path)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(PcdFormatError, match="cannot read"):
        read_pcd(tmp_path / "nope.pcd")


def test_directory(tmp_path: Path) -> None:
    with pytest.raises(PcdFormatError, match="cannot read"):
        read_pcd(tmp_path)


def test_no_xyz_fields() -> None:
    text = header("a b c") + b"1 2 3\n4 5 6\n7 8 9\n"
    with pytest.raises(InvalidCloud, match="no x/y/z field"):
        parse_pcd(text)
    text = header("x y intensity") + b"1 2 3\n4 5 6\n7 8 9\n"
    with pytest.raises(InvalidCloud, match="no z field"):
        parse_pcd(text)


def test_not_a_pcd() -> None:
    with pytest.raises(PcdFormatError, match="no DATA line"):
        parse_pcd(b"hello world\nthis is not a point cloud\n")


def test_garbled_binary_noise() -> None:
    noise = np.random.default_rng(0).integers(0, 256, size=4096, dtype=np.uint8).tobytes()
    with pytest.raises(PcdFormatError):
        parse_pcd(noise)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (header(data="binary_fancy") + b"", "unknown PCD DATA encoding"),
        (header().replace(b"WIDTH 3", b"WIDTH three"), "invalid PCD header"),
        (header().replace(b"SIZE 4 4 4", b"SIZE 4 4"), "3 fields but 2 sizes"),
        (header().replace(b"TYPE F F F", b"TYPE F F Q"), "invalid PCD header"),
        (header().replace(b"SIZE 4 4 4", b"SIZE 4 4 3"), "unsupported PCD field"),
        (header().replace(b"FIELDS x y z\n", b""), "no FIELDS line"),
        (header().replace(b"POINTS 3\n", b""), "no POINTS line"),
    ],
)
def test_garbled_header(text: bytes, match: str) -> None:
    with pytest.raises(PcdFormatError, match=match):
        parse_pcd(text + b"1 2 3\n4 5 6\n7 8 9\n")


def test_garbled_ascii_values() -> None:
    with pytest.raises(PcdFormatError, match="garbled PCD data"):
        parse_pcd(header() + b"1 2 3\n4 five 6\n7 8 9\n")
    with pytest.raises(PcdFormatError, match="row 2 has 2 values"):
        parse_pcd(header() + b"1 2 3\n4 5\n7 8 9\n")


def test_header_lies_width_height() -> None:
    with pytest.raises(PcdFormatError, match="lies about the point count"):
        parse_pcd(header(width=3, points=4) + b"1 2 3\n4 5 6\n7 8 9\n1 1 1\n")


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_header_lies_more_points_than_data(tmp_path: Path, encoding: str) -> None:
    path = tmp_path / "c.pcd"
    write_pcd(path, np.ones((10, 3), np.float32), encoding)
    data = path.read_bytes().replace(b"WIDTH 10", b"WIDTH 12").replace(b"POINTS 10", b"POINTS 12")
    with pytest.raises(PcdFormatError, match="header"):
        parse_pcd(data)


@pytest.mark.parametrize("encoding", ["ascii", "binary"])
def test_header_lies_fewer_points_than_data(tmp_path: Path, encoding: str) -> None:
    path = tmp_path / "c.pcd"
    write_pcd(path, np.ones((10, 3), np.float32), encoding)
    data = path.read_bytes().replace(b"WIDTH 10", b"WIDTH 8").replace(b"POINTS 10", b"POINTS 8")
    with pytest.raises(PcdFormatError, match="header"):
        parse_pcd(data)


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_truncated(tmp_path: Path, encoding: str) -> None:
    path = tmp_path / "c.pcd"
    write_pcd(path, np.tile(np.arange(30, dtype=np.float32).reshape(10, 3), (20, 1)), encoding)  # compressible
    data = path.read_bytes()
    assert f"DATA {encoding}\n".encode() in data
    with pytest.raises(PcdFormatError, match="truncated"):
        parse_pcd(data[: len(data) - 20])


def test_truncated_inside_header(tmp_path: Path) -> None:
    path = tmp_path / "c.pcd"
    write_pcd(path, np.ones((5, 3), np.float32), "binary")
    with pytest.raises(PcdFormatError, match="no DATA line"):
        parse_pcd(path.read_bytes()[:40])


def test_truncated_real_frame(shared_data: Path) -> None:
    data = (shared_data / "table_scene_mug_stereo_textured.pcd").read_bytes()
    with pytest.raises(PcdFormatError, match="truncated"):
        parse_pcd(data[: len(data) // 2])


def test_corrupt_compressed_block(tmp_path: Path) -> None:
    path = tmp_path / "c.pcd"
    write_pcd(path, np.tile(np.arange(30, dtype=np.float32).reshape(10, 3), (50, 1)), "binary_compressed")
    data = bytearray(path.read_bytes())
    start = data.index(b"DATA binary_compressed\n") + len(b"DATA binary_compressed\n") + 8
    data[start : start + 64] = b"\xff" * 64
    with pytest.raises(PcdFormatError, match="corrupt binary_compressed data: the LZF block") as info:
        parse_pcd(bytes(data))
    assert "NoneType" not in str(info.value)


def test_compressed_size_words_lie(tmp_path: Path) -> None:
    path = tmp_path / "c.pcd"
    write_pcd(path, np.ones((50, 3), np.float32), "binary_compressed")
    data = path.read_bytes()
    start = data.index(b"DATA binary_compressed\n") + len(b"DATA binary_compressed\n")
    comp, _ = struct.unpack("<II", data[start : start + 8])
    bad = data[:start] + struct.pack("<II", comp, 50 * 12 + 4) + data[start + 8 :]
    with pytest.raises(PcdFormatError, match="header lies"):
        parse_pcd(bad)


def test_write_bad_input(tmp_path: Path) -> None:
    with pytest.raises(InvalidCloud):
        write_pcd(tmp_path / "x.pcd", np.zeros((3, 2)), "binary")
    with pytest.raises(PcdFormatError, match="unknown PCD encoding"):
        write_pcd(tmp_path / "x.pcd", np.zeros((3, 3)), "zip")


# ---- reliability: every bad header is one PcdFormatError naming the key, and nothing unbounded ----------------

@pytest.mark.parametrize(
    ("text", "match"),
    [
        (header(fields="x y x"), "FIELDS names x more than once"),
        (header().replace(b"VERSION 0.7", b"VERSION abc"), "VERSION 'abc' is not a PCD version"),
        (header().replace(b"VIEWPOINT 0 0 0 1 0 0 0", b"VIEWPOINT 0 0 x"), "VIEWPOINT '0 0 x' must be 7 finite"),
        (header().replace(b"VIEWPOINT 0 0 0 1 0 0 0", b"VIEWPOINT 0 0 0 nan 0 0 0"), "VIEWPOINT"),
        (header(size="4 -4 4"), "SIZE '-4' is not a whole number"),
        (header(count="1 1 0"), "COUNT 0 of field z"),
        (header(count="1 1 1e12"), "COUNT '1e12' is not a whole number"),
        (header(count="1 1 1_000"), "COUNT '1_000' is not a whole number"),
        (header().replace(b"WIDTH 3", b"WIDTH -3"), "WIDTH '-3'"),
        (header().replace(b"HEIGHT 1", b"HEIGHT 1\nHEIGHT 1"), "HEIGHT appears twice"),
        (header(type_="F F f").replace(b"SIZE 4 4 4", b"SIZE 4 4 3"), "unsupported PCD field type/size F3 of field z"),
    ],
)
def test_bad_header_names_the_key(text: bytes, match: str) -> None:
    with pytest.raises(PcdFormatError, match=match):
        parse_pcd(text + b"1 2 3\n4 5 6\n7 8 9\n")


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (header("x y z w", "4 4 4 4", "F F F F", "1 1 1 1000000000000", width=2, data="binary"), "sum of COUNT"),
        (header(width=10**11, data="binary"), "PCD POINTS 100000000000 is over the limit"),
        (header("x y z w", "4 4 4 8", "F F F F", "1 1 1 4000", width=10**5, data="binary"), "data size in bytes"),
        (header(" ".join(f"f{i}" for i in range(300)) + " x y z", " ".join(["4"] * 303), " ".join(["F"] * 303),
                " ".join(["1"] * 303), width=1, data="binary"), "FIELDS count 303 is over the limit of 256"),
    ],
)
def test_header_limits_refused_before_allocating(text: bytes, match: str) -> None:
    with pytest.raises(PcdFormatError, match=match):
        parse_pcd(text)


def test_padding_fields_may_repeat_and_pcd_06_is_read() -> None:
    text = header("x _ y _ z", "4 4 4 4 4", "F F F F F", "1 1 1 1 1", width=1) + b"1 0 2 0 3\n"
    np.testing.assert_array_equal(parse_pcd(text), [[1, 2, 3]])
    v06 = b"VERSION .6\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3\n4 5 6\n"
    np.testing.assert_array_equal(parse_pcd(v06), [[1, 2, 3], [4, 5, 6]])


def test_non_regular_files_refused() -> None:
    with pytest.raises(PcdFormatError, match="not a regular file"):
        read_pcd("/dev/zero")
