"""``vinerow replay``: the exact command-line contract, outputs, JSON summary, damaged bags, bad arguments."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from vinerow.cli import main
from vinerow.io.bags import write_cloud_bag

SLOPE, D0 = 0.1, 0.6


def frames(n: int, seed: int = 5) -> list[tuple[float, np.ndarray]]:
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.linspace(-0.35, 0.35, 80), np.linspace(-0.5, 0.25, 60))
    out = []
    for i in range(n):
        z = D0 + SLOPE * x + rng.normal(0.0, 0.001, x.shape)
        out.append((1700000000.0 + i / 30.0, np.stack([x, y, z], axis=-1).astype(np.float32)))
    return out


def far(stamp: float) -> tuple[float, np.ndarray]:
    rng = np.random.default_rng(1)
    return stamp, (rng.normal(size=(60, 80, 3)) * 0.05 + np.array([0.0, 0.0, 2.5])).astype(np.float32)


def run_json(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, dict[str, object], str]:
    rc = main(["replay", *argv, "--json", "--no-progress"])
    cap = capsys.readouterr()
    return rc, (json.loads(cap.out) if rc == 0 else {}), cap.err


@pytest.mark.parametrize("name", ["run.bag", "run_db3", "run.mcap"])
def test_json_summary_contract(tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str) -> None:
    fr = [*frames(6), far(1700000001.0)]
    bag = write_cloud_bag(tmp_path / name, fr)
    rc, s, _ = run_json(capsys, str(bag), "--out", str(tmp_path / "out"))
    assert rc == 0
    assert s["frames"] == 7
    assert s["frames_with_plane"] == 6
    assert isinstance(s["fps"], float)
    assert s["fps"] > 0
    per = s["per_frame"]
    assert isinstance(per, list)
    assert [p["stamp"] for p in per] == pytest.approx([t for t, _ in fr])
    assert set(per[0]) == {"stamp", "normal", "offset", "inliers"}
    norm = math.hypot(SLOPE, 1.0)
    np.testing.assert_allclose(per[0]["normal"], [SLOPE / norm, 0.0, -1.0 / norm], atol=3e-3)
    assert per[0]["offset"] == pytest.approx(D0 / norm, abs=3e-3)
    assert per[-1] == {"stamp": pytest.approx(fr[-1][0]), "normal": None, "offset": None, "inliers": None}
    for f in ("frames.csv", "fig_4_7.png", "replay.mcap"):
        assert (tmp_path / "out" / f).stat().st_size > 0


def test_plane_options_change_the_fit(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_cloud_bag(tmp_path / "r.bag", frames(3))
    # a crop box beyond the wall leaves nothing to fit
    rc, s, _ = run_json(capsys, str(bag), "--out", str(tmp_path / "o1"), "--crop-z", "1.5", "2.0")
    assert rc == 0
    assert s["frames_with_plane"] == 0
    rc, s, _ = run_json(capsys, str(bag), "--out", str(tmp_path / "o2"), "--no-crop", "--threshold", "0.005",
                        "--seed", "3")
    assert rc == 0
    assert s["frames_with_plane"] == 3
    inl = [p["inliers"] for p in s["per_frame"]]  # type: ignore[union-attr]
    rc, s2, _ = run_json(capsys, str(bag), "--out", str(tmp_path / "o3"), "--no-crop", "--threshold", "0.0005")
    assert [p["inliers"] for p in s2["per_frame"]] < inl  # type: ignore[union-attr,operator]
    rc, _, err = run_json(capsys, str(bag), "--no-crop", "--crop-y", "-1", "1")
    assert rc == 2
    assert "cannot be combined" in err


def test_topic_choice_and_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_cloud_bag(tmp_path / "r.bag", frames(2), topic="/cam/points")
    rc, s, _ = run_json(capsys, str(bag), "--topic", "/cam/points", "--out", str(tmp_path / "o"))
    assert rc == 0
    assert s["frames"] == 2
    rc, _, err = run_json(capsys, str(bag), "--topic", "/nope")
    assert rc == 2
    assert "no topic /nope; PointCloud2 topics in this bag: /cam/points" in err
    rc, _, err = run_json(capsys, str(tmp_path / "missing.bag"))
    assert rc == 2
    assert "no such bag" in err
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"not a bag at all")
    rc, _, err = run_json(capsys, str(junk))
    assert rc == 2
    assert err.startswith("vinerow replay: error:")
    out_file = tmp_path / "file"
    out_file.write_text("x")
    rc, _, err = run_json(capsys, str(bag), "--topic", "/cam/points", "--out", str(out_file))
    assert rc == 2
    assert "not a folder" in err


def test_truncated_bag_counts_skipped_and_default_out_dir(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_cloud_bag(tmp_path / "full.bag", frames(10))
    cut = tmp_path / "cut.bag"
    data = bag.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.6)])
    rc = main(["replay", str(cut), "--no-progress"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "frames from /LatCam/depth/color/points (ros1)" in out
    assert "warning: bag index unreadable" in out
    assert (tmp_path / "cut_replay" / "frames.csv").exists()
    rc, s, _ = run_json(capsys, str(cut), "--out", str(tmp_path / "o"))
    assert 4 <= int(s["frames"]) <= 7  # type: ignore[call-overload]
    assert s["salvaged"] is True


def test_progress_bar_goes_to_stderr(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_cloud_bag(tmp_path / "r.bag", frames(3))
    rc = main(["replay", str(bag), "--json", "--out", str(tmp_path / "o")])
    cap = capsys.readouterr()
    assert rc == 0
    json.loads(cap.out)  # stdout is only the JSON object
    assert "frame" in cap.err


def test_help_describes_the_command(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["replay", "--help"])
    text = capsys.readouterr().out
    words = ("--topic", "--out", "--json", "--threshold", "--no-crop", "--crop-z", "--crop-y", "--seed", "Foxglove",
             "--initial-state", "--decision-topic", "--cmd-vel-topic", "--cloud-stride", "rejected",
             "/motion_control/decision", "/cmd_vel")
    for word in words:
        assert word in text
    from vinerow.io.replay import CLOUD_RATE_HZ

    assert f"at most {CLOUD_RATE_HZ:g} clouds per second" in " ".join(text.split())


def test_empty_out_is_refused_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_cloud_bag(tmp_path / "run.bag", frames(2))
    with pytest.raises(SystemExit) as info:
        main(["replay", str(bag), "--out", ""])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "--out" in err
    assert "empty path" in err


@pytest.mark.parametrize("failure", [OSError(28, "No space left on device"), KeyboardInterrupt()])
def test_a_failed_write_leaves_no_output(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                        monkeypatch: pytest.MonkeyPatch, failure: BaseException) -> None:
    bag = write_cloud_bag(tmp_path / "run.bag", frames(3))

    def fail(result: object, path: Path) -> Path:
        path.write_bytes(b"\x89PNG partial")
        raise failure

    monkeypatch.setattr("vinerow.io.replay.write_plot", fail)
    rc = main(["replay", str(bag), "--out", str(tmp_path / "out"), "--no-progress"])
    assert rc == (1 if isinstance(failure, OSError) else 130)
    assert not (tmp_path / "out").exists()  # frames.csv was written first, and removed with the rest
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_summary_explains_rejected_planes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from replay_bags import tilted_frames

    bag = write_cloud_bag(tmp_path / "tilt.bag", tilted_frames(5))
    rc = main(["replay", str(bag), "--no-progress", "--out", str(tmp_path / "o")])
    out = capsys.readouterr().out
    assert rc == 0
    assert "5 with a plane, 5 of them rejected (tilt 5), 0 measured, 0 skipped" in out
    assert "  warning: 5 of 5 planes found were rejected and not used as measurements: 5 tilted" in out
    assert "  warning: no frame gave a wall measurement" in out
    assert "initial state: fresh filter (the bag has no recorded estimate)" in out
    rc, s, _ = run_json(capsys, str(bag), "--out", str(tmp_path / "o2"))
    assert s["rejected"] == {"tilt": 5}
    assert s["frames_measured"] == 0


def test_recorded_decisions_and_initial_state_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from replay_bags import robot_bag

    bag = robot_bag(tmp_path / "robot.bag", 12)
    rc = main(["replay", str(bag), "--no-progress", "--out", str(tmp_path / "o")])
    out = capsys.readouterr().out
    assert rc == 0
    assert "decisions: " in out
    assert ("first disagreement at 0.000 s (frame 0, stamp 1700000000.000 s): recorded goStraight, "
            "replayed goCloser") in out
    assert "initial state: fresh filter, although the bag holds the robot's recorded estimate" in out
    rc, s, _ = run_json(capsys, str(bag), "--out", str(tmp_path / "o2"), "--initial-state", "bag")
    assert rc == 0
    assert s["recorded"]["decisions"]["agreement_pct"] == 100.0  # type: ignore[index]
    assert s["initial_state"]["used"] == "bag"  # type: ignore[index]
    rc, s, _ = run_json(capsys, str(bag), "--out", str(tmp_path / "o3"), "--decision-topic", "/other",
                        "--cmd-vel-topic", "/none")
    assert s["recorded"] == {"decisions": None, "commands": None}


def test_cloud_stride_zero_writes_no_cloud(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from rosbags.rosbag2 import Reader

    bag = write_cloud_bag(tmp_path / "r.bag", frames(2))
    rc, _, _ = run_json(capsys, str(bag), "--out", str(tmp_path / "o"), "--cloud-stride", "0")
    assert rc == 0
    with Reader(tmp_path / "o" / "replay.mcap") as r:
        topics = {c.topic for c in r.connections}
    assert "/vinerow/cloud" not in topics
    assert {"/tf_static", "/vinerow/plane_marker"} <= topics


@pytest.mark.parametrize(("argv", "words"), [
    (["--initial-state", "warm"], "argument --initial-state: invalid choice: 'warm'"),
    (["--decision-topic", "decision"], "argument --decision-topic: 'decision' is not a topic name"),
    (["--cmd-vel-topic", "/cmd vel"], "argument --cmd-vel-topic: '/cmd vel' is not a topic name"),
    (["--cloud-stride", "-1"], "--cloud-stride"),
    (["--cloud-stride", "2.5"], "--cloud-stride"),
])
def test_bad_new_options_are_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str],
                                             words: str) -> None:
    bag = write_cloud_bag(tmp_path / "run.bag", frames(1))
    with pytest.raises(SystemExit) as info:
        main(["replay", str(bag), *argv])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert words in err


def test_initial_state_bag_without_recording_is_one_line_exit_2(tmp_path: Path,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_cloud_bag(tmp_path / "run.bag", frames(2))
    rc = main(["replay", str(bag), "--initial-state", "bag", "--no-progress", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1
    assert "--initial-state bag needs the robot's recorded decisions" in err
    assert not (tmp_path / "o").exists()
