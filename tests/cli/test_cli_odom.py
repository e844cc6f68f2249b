"""`vinerow odom FILE.csv [--json] [--plot FILE]` on a log written from a SimRobot run."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from vinerow.cli import main
from vinerow.estimation.odometry import CSV_HEADER, format_encoder_line
from vinerow.records import Pose2D, VelocityCommand
from vinerow.sim.robot import SimRobot, SimRobotConfig
from vinerow.vehicle.arbiter import Arbiter


def _write_log(path: Path) -> tuple[Pose2D, float]:
    """Arbiter + SimRobot through straight, tracking, sideways and rotation; counters start near int32 max."""
    start = 2**31 - 3000
    robot = SimRobot(SimRobotConfig(encoder_start_ticks=(start, start - 7, start + 11, start)))
    arb = Arbiter.autonomous()
    plan = (
        [VelocityCommand(0.4)] * 80
        + [VelocityCommand(0.3, 0.0, 0.15)] * 100
        + [VelocityCommand(0.0, -0.2)] * 150
        + [VelocityCommand(0.0, 0.0, 0.3)] * 120
        + [VelocityCommand(-0.3, 0.0, -0.1)] * 170
    )
    lines = [",".join(CSV_HEADER)]
    t = 0.0
    travelled = 0.0
    wrapped = False
    for i, cmd in enumerate(plan):
        out = arb.step(t, planner=cmd, wheels_mode=robot.state.settled_mode)
        for _ in range(5):
            s = robot.step(out.drive, 0.02)
            travelled += abs(s.speed_mps) * 0.02
        t += 0.1
        reading = robot.encoder_reading()
        wrapped |= any(c < 0 for c in reading.ticks)
        lines.append(format_encoder_line(reading))
        if i == 200:
            lines.append(lines[-1].replace(",", ",", 1))  # the same line again: repeated stamp
        if i == 300:
            back = reading.stamp_s - 0.35
            lines.append(f"{back:.6f}," + lines[-1].split(",", 1)[1])  # a stamp going backwards
        if i == 400:
            lines.append("12.5,17,garbage,,2wd")  # garbled
    assert wrapped
    path.write_text("\n".join(lines) + "\n")
    return robot.state.pose, travelled


def test_odom_json_matches_ground_truth(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "enc.csv"
    truth, travelled = _write_log(log)
    plot = tmp_path / "path.png"
    assert main(["odom", str(log), "--json", "--plot", str(plot)]) == 0
    cap = capsys.readouterr()
    out = json.loads(cap.out)
    assert out["skipped"] == 3
    assert "3 of" in cap.err
    assert travelled > 10
    err = math.hypot(out["x"] - truth.x_m, out["y"] - truth.y_m)
    assert err < 0.005 * travelled
    assert abs(math.degrees(out["yaw"] - truth.yaw_rad)) < 1.0
    assert plot.stat().st_size > 1000
    assert set(out) >= {"x", "y", "yaw", "skipped"}


def test_odom_text_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "enc.csv"
    log.write_text("stamp,RL,RR,FR,FL,mode,steer\n0,0,0,0,0,2wd,0\n1,4096,4096,4096,4096,2wd,0\n")
    assert main(["odom", str(log)]) == 0
    text = capsys.readouterr().out
    assert "x = 0.8168 m" in text  # one wheel turn: 2 pi 0.13 m
    assert "skipped = 0" in text


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("", "empty"),
        ("a,b,c\n1,2,3\n", "header"),
        ("stamp,RL,RR,FR,FL,mode,steer\nnot,a,number,,,,\n", "no usable"),
    ],
)
def test_odom_bad_logs_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str, message: str) -> None:
    log = tmp_path / "bad.csv"
    log.write_text(content)
    assert main(["odom", str(log)]) == 2
    assert message in capsys.readouterr().err


def test_odom_binary_file_and_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "bin.csv"
    log.write_bytes(b"\xff\xfe\x00\x81")
    assert main(["odom", str(log)]) == 2
    assert "cannot read" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["odom", str(tmp_path / "nope.csv")])
    assert exc.value.code == 2


def test_odom_unwritable_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "enc.csv"
    log.write_text("stamp,RL,RR,FR,FL,mode,steer\n0,0,0,0,0,2wd,0\n1,10,10,10,10,2wd,0\n")
    assert main(["odom", str(log), "--plot", str(tmp_path / "no" / "dir" / "p.png")]) == 2
    assert "plot" in capsys.readouterr().err


def _straight_log(path: Path, n: int = 100, outlier: str | None = None) -> None:
    rows = [f"{outlier if outlier and i == n // 2 else f'{0.1 * i:.3f}'},{40 * i},{40 * i},{40 * i},{40 * i},2wd,0"
            for i in range(n)]
    path.write_text("\n".join([",".join(CSV_HEADER), *rows]) + "\n")


@pytest.mark.parametrize("outlier", ["1e308", "1_000", "1e11"])
def test_one_absurd_stamp_is_one_skipped_line(tmp_path: Path, capsys: pytest.CaptureFixture[str], outlier: str) -> None:
    log = tmp_path / "enc.csv"
    _straight_log(log, outlier=outlier)
    assert main(["odom", str(log), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["skipped"] == 1
    assert out["used_fraction"] == pytest.approx(0.99)
    assert out["x"] == pytest.approx(99 * 40 * 2 * math.pi * 0.13 / 4096, rel=1e-3)


def test_mostly_unusable_log_exits_2_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "enc.csv"
    _straight_log(log, 200)
    lines = log.read_text().splitlines()
    log.write_text("\n".join(lines[:2] + [ln.replace("2wd", "zzz") for ln in lines[2:]]) + "\n")
    assert main(["odom", str(log)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert "no usable log" in err
    _straight_log(log, 10)
    with pytest.raises(SystemExit) as info:
        main(["odom", str(log), "--min-used", "1.5"])
    assert info.value.code == 2
    assert "--min-used" in capsys.readouterr().err


def test_plot_on_a_full_disk_exits_1_and_leaves_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    import errno

    import matplotlib.figure

    log = tmp_path / "enc.csv"
    _straight_log(log)

    def full(self: object, fname: object, **_: object) -> None:
        Path(str(fname)).write_bytes(b"\x89PNG")  # a partial file, then the disk is full
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", full)
    assert main(["odom", str(log), "--plot", str(tmp_path / "path.png")]) == 1
    err = capsys.readouterr().err
    assert "No space left on device" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["enc.csv"]


def test_devices_are_not_logs(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:  # refused by the argument type, before anything is read
        main(["odom", "/dev/zero"])
    assert info.value.code == 2
    assert "not a regular file" in capsys.readouterr().err
