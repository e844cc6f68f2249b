"""``vinerow plane``: the exact CLI contract, in-process, plus one real subprocess run."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vinerow.cli import main
from vinerow.io.pcd import write_pcd
from vinerow.sim.synthetic import synthetic_wall_frame

REPO = Path(__file__).resolve().parents[2]
TABLE = "table_scene_mug_stereo_textured.pcd"


@pytest.fixture(scope="module")
def wall_pcd(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray, float]:
    frame = synthetic_wall_frame(np.random.default_rng(11), distance_m=0.6, yaw_deg=7.0)
    path = tmp_path_factory.mktemp("pcd") / "wall.pcd"
    write_pcd(path, frame.points, "binary_compressed")
    return path, frame.normal, frame.offset_m


def run_json(capsys: pytest.CaptureFixture[str], *argv: str) -> dict:
    assert main(["plane", *argv, "--json"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1  # exactly one JSON object on one line
    return json.loads(out)


def test_json_contract(capsys: pytest.CaptureFixture[str], wall_pcd) -> None:
    path, normal, offset = wall_pcd
    res = run_json(capsys, str(path))
    assert set(res) == {"normal", "offset", "inliers", "points", "ms"}
    n = np.array(res["normal"])
    assert n.shape == (3,)
    assert abs(np.linalg.norm(n) - 1) < 1e-9
    assert np.degrees(np.arccos(min(1.0, n @ normal))) < 0.1
    assert abs(res["offset"] - offset) < 2e-3
    assert isinstance(res["inliers"], int)
    assert isinstance(res["points"], int)
    assert 0 < res["inliers"] <= res["points"]
    assert 200_000 < res["points"] < 260_000
    assert res["ms"] > 0


def test_options_change_the_fit(capsys: pytest.CaptureFixture[str], wall_pcd) -> None:
    path = str(wall_pcd[0])
    base = run_json(capsys, path)
    nocrop = run_json(capsys, path, "--no-crop")
    assert nocrop["points"] > base["points"]
    narrow = run_json(capsys, path, "--crop-z", "0.3", "0.9", "--crop-y", "-0.2", "0.2")
    assert narrow["points"] < base["points"]
    loose = run_json(capsys, path, "--threshold", "0.05")
    assert loose["inliers"] > base["inliers"]  # leaves 2-5 cm proud now count
    a = run_json(capsys, path, "--seed", "3")
    b = run_json(capsys, path, "--seed", "3")
    assert a["normal"] == b["normal"]
    assert a["inliers"] == b["inliers"]


def test_summary(capsys: pytest.CaptureFixture[str], shared_data: Path) -> None:
    assert main(["plane", str(shared_data / TABLE)]) == 0
    out = capsys.readouterr().out
    assert "plane n = (" in out
    assert "inliers" in out
    assert "crop+fit" in out
    assert len(out.strip().splitlines()) == 3


@pytest.mark.parametrize(
    ("content", "extra", "match"),
    [
        (b"", [], "empty file"),
        (b"not a pcd\n", [], "no DATA line"),
        (b"VERSION .7\nFIELDS a b c\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nPOINTS 1\nDATA ascii\n1 2 3\n", [], "no x/y/z"),
        (b"VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nPOINTS 2\nDATA ascii\n1 2 3\n", [], "POINTS 2"),
        (b"VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 3\nPOINTS 2\nDATA ascii\n1 2 3\n", [], "lies"),
        (b"VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nPOINTS 2\nDATA ascii\nnan 0 0\n1 2 3\n",
         ["--no-crop"], "only 1 finite"),
        (b"VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nPOINTS 2\nDATA ascii\nnan 0 0\nnan 2 3\n",
         [], "no finite points"),
        (b"VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 4\nPOINTS 4\nDATA ascii\n"
         b"0 0 0.5\n0.1 0 0.6\n0.2 0 0.7\n0.3 0 0.8\n", [], "collinear"),
        (b"VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 3\nPOINTS 3\nDATA ascii\n"
         b"0 0 5\n1 0 5\n0 1 5\n", [], "crop box"),
    ],
)
def test_bad_input_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, content: bytes, extra: list[str], match: str
) -> None:
    path = tmp_path / "bad.pcd"
    path.write_bytes(content)
    assert main(["plane", str(path), *extra]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("vinerow plane: error:")
    assert match in lines[0]


def test_missing_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["plane", str(tmp_path / "missing.pcd")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_conflicting_and_bad_options(capsys: pytest.CaptureFixture[str], shared_data: Path) -> None:
    path = str(shared_data / TABLE)
    assert main(["plane", path, "--no-crop", "--crop-z", "0.1", "2"]) == 2
    assert "--no-crop" in capsys.readouterr().err
    assert main(["plane", path, "--crop-z", "2", "1"]) == 2
    assert "min < max" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["plane", path, "--threshold", "-1"])
    assert exc.value.code == 2
    capsys.readouterr()


def test_help_mentions_contract(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["plane", "--help"])
    out = capsys.readouterr().out
    for flag in ("--threshold", "--no-crop", "--crop-z", "--crop-y", "--seed", "--json"):
        assert flag in out


def test_subprocess_console_script(shared_data: Path) -> None:
    # the console script installed beside this interpreter (a venv's bin/), else the one on PATH
    beside = Path(sys.executable).with_name("vinerow")
    exe = beside if beside.exists() else Path(shutil.which("vinerow") or beside)
    assert exe.exists(), f"console script missing: {exe}"
    proc = subprocess.run(
        [str(exe), "plane", str(shared_data / TABLE), "--no-crop", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    res = json.loads(proc.stdout)
    assert res["points"] == 209280
    assert res["inliers"] >= 123727  # PCL's count on this frame (tests/perception/test_plane_fit.py)
    bad = subprocess.run(
        [str(exe), "plane", str(shared_data / "README.md")], capture_output=True, text=True, timeout=120, check=False
    )
    assert bad.returncode == 2
    assert len(bad.stderr.strip().splitlines()) == 1


def test_negative_numbers_with_exponents_are_option_values(capsys: pytest.CaptureFixture[str], wall_pcd) -> None:
    path, _, _ = wall_pcd
    a = run_json(capsys, str(path), "--crop-y", "-1e-1", "0.3")
    b = run_json(capsys, str(path), "--crop-y", "-0.1", "0.3")
    assert a["points"] == b["points"]
    assert a["normal"] == b["normal"]


def test_collinear_cloud_is_not_a_plane(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 0.5, 200)
    line = np.column_stack([t - 0.2, 0.05 + 0 * t, 0.5 + 0.2 * t]) + rng.normal(0.0, 1e-4, (200, 3))
    write_pcd(tmp_path / "line.pcd", line)
    assert main(["plane", str(tmp_path / "line.pcd")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "along a line" in err


def test_a_bad_file_never_stops_the_others(capsys: pytest.CaptureFixture[str], tmp_path: Path, wall_pcd) -> None:
    path, _, _ = wall_pcd
    dup = tmp_path / "dup.pcd"
    dup.write_bytes(b"VERSION 0.7\nFIELDS x y x\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\nHEIGHT 1\n"
                    b"POINTS 1\nDATA ascii\n1 2 3\n")
    assert main(["plane", str(dup), "/dev/zero", str(path), "--json"]) == 2
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    assert out["failed"] == 2
    assert out["files"][2]["inliers"] > 0
    assert "more than once" in out["files"][0]["error"]
    assert "not a regular file" in out["files"][1]["error"]
    assert "Traceback" not in cap.err
