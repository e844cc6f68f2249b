"""Bad input at the command line: one line on stderr, a non-zero status, no traceback, and no work lost.

Each test here is a case a first user hit: argparse's multi-line usage dumps, a bad ``--out`` found only
after a whole simulation, a binary world file's traceback, a typo in the last ``compare`` pair, a
``--plot`` with an unknown extension after the work was done, a write error on stdout.
"""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vinerow.cli import main
from vinerow.io.bags import write_cloud_bag

ROOT = Path(__file__).resolve().parents[2]
SAC = "sac_plane_test.pcd"  # one of the real frames of the shared_data fixture (tests/shared_data.py)
TERRA = ["terra", "--soil", "sandy loam", "--radius", "0.13", "--width", "0.08", "--load", "147", "--slip", "0.2"]


def one_line_error(capsys: pytest.CaptureFixture[str], *fragments: str) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for f in fragments:
        assert f in lines[0], lines[0]
    return lines[0]


def no_run(*_args: Any, **_kwargs: Any) -> Any:
    raise AssertionError("the work started although the arguments were bad")


def small_bag(path: Path) -> Path:
    x, y = np.meshgrid(np.linspace(-0.3, 0.3, 40), np.linspace(-0.4, 0.2, 30))
    cloud = np.stack([x, y, 0.6 + 0.1 * x], axis=-1).astype(np.float32)
    return write_cloud_bag(path, [(1.0 + i / 30.0, cloud) for i in range(3)])


# ---- argument errors are one line -----------------------------------------------------------------------------

@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["plane", "x.pcd", "--seed", "-1"], "--seed"),
        (["plane", "x.pcd", "--threshold", "nan"], "finite"),
        (["odom", "/nonexistent/enc.csv"], "no such file"),
        (["sim", "--speed", "-1"], "must be positive"),
        (["sim", "--world", "/nonexistent/w.json"], "no such file"),
        (["terra", "--soil", "sandy loam"], "required"),
        (["replay"], "BAG"),
        (["nosuchcommand"], "invalid choice"),
    ],
)
def test_argument_errors_are_one_line(argv: list[str], fragment: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    one_line_error(capsys, fragment, "--help")


def test_no_command_prints_help_and_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 2
    out = capsys.readouterr().out
    assert "COMMAND" in out
    assert "docs/cli.md" in out


# ---- sim ---------------------------------------------------------------------------------------------------

@pytest.mark.parametrize(
    ("extra", "fragments"),
    [
        (["--controller", "magic"], ("unknown controller", "thesis, tracking, mission")),
        (["--filter", "magic"], ("unknown filter", "cv")),
    ],
)
def test_sim_bad_names_refused_before_the_run(extra: list[str], fragments: tuple[str, ...],
                                              monkeypatch: pytest.MonkeyPatch,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr("vinerow.sim.scenarios.run_scenario", no_run)
    assert main(["sim", *extra]) == 2
    one_line_error(capsys, *fragments)


def test_sim_out_is_a_file_refused_before_the_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr("vinerow.sim.scenarios.run_scenario", no_run)
    f = tmp_path / "afile"
    f.write_text("x")
    assert main(["sim", "--out", str(f)]) == 2
    one_line_error(capsys, "--out", "not a folder")
    assert main(["sim", "--out", str(f / "sub")]) == 2  # below a file
    one_line_error(capsys, "--out", "not a folder")


def test_sim_unwritable_out_refused_before_the_run(monkeypatch: pytest.MonkeyPatch,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr("vinerow.sim.scenarios.run_scenario", no_run)
    assert main(["sim", "--out", "/proc/vinerow-cannot-be-here"]) == 2  # nothing can be created in /proc
    one_line_error(capsys, "--out", "cannot write")


def test_sim_binary_world_file_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    w = tmp_path / "world.json"
    w.write_bytes(bytes(range(128, 256)) * 10)
    assert main(["sim", "--world", str(w), "--json"]) == 2
    one_line_error(capsys, "not a world file")


def test_sim_progress_in_a_log_is_a_few_lines_not_thousands(tmp_path: Path) -> None:
    err = tmp_path / "err.txt"
    with err.open("wb") as f:
        proc = subprocess.run(
            [sys.executable, "-m", "vinerow", "sim", "--scenario", "straight", "--max-time", "6",
             "--out", str(tmp_path / "run")],
            stdout=subprocess.PIPE, stderr=f, cwd=ROOT, check=False, timeout=300,
        )
    assert proc.returncode == 0
    text = err.read_bytes()
    assert b"simulating" in text
    assert text.count(b"\r") <= 6, text
    assert b"\x1b" not in text  # no terminal escapes in a log
    assert b"lateral_error_rms_m" in proc.stdout


# ---- replay ------------------------------------------------------------------------------------------------

def test_replay_bad_out_refused_before_the_replay(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    bag = small_bag(tmp_path / "run.bag")
    monkeypatch.setattr("vinerow.io.replay.replay_bag", no_run)
    assert main(["replay", str(bag), "--out", "/proc/vinerow-cannot-be-here", "--no-progress"]) == 2
    one_line_error(capsys, "--out", "cannot write")
    f = tmp_path / "afile"
    f.write_text("x")
    assert main(["replay", str(bag), "--out", str(f / "sub"), "--no-progress"]) == 2
    one_line_error(capsys, "--out", "not a folder")


def test_replay_missing_bag_creates_no_output_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert main(["replay", str(tmp_path / "missing.bag"), "--out", str(out)]) == 2
    one_line_error(capsys, "no such bag")
    assert not out.exists()


def test_replay_default_out_beside_the_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = small_bag(tmp_path / "field.day1.bag")
    assert main(["replay", str(bag), "--no-progress"]) == 0
    assert (tmp_path / "field.day1_replay" / "frames.csv").is_file()  # only the extension is dropped
    capsys.readouterr()


@pytest.mark.parametrize("cmd", ["plane", "replay"])
@pytest.mark.parametrize("flag", ["--crop-z", "--crop-y"])
def test_reversed_crop_range_names_the_flag(cmd: str, flag: str, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    target = str(tmp_path / SAC) if cmd == "plane" else str(small_bag(tmp_path / "r.bag"))  # refused before reading
    assert main([cmd, target, flag, "1.0", "0.1", "--json"]) == 2
    one_line_error(capsys, flag, "min < max")


# ---- compare -----------------------------------------------------------------------------------------------

def test_compare_typo_in_last_pair_refused_before_any_run(monkeypatch: pytest.MonkeyPatch,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr("vinerow.sim.scenarios.run_scenario", no_run)
    assert main(["compare", "--runs", "thesis/thesis", "trackin/cv"]) == 2
    one_line_error(capsys, "trackin/cv", "unknown controller")
    assert main(["compare", "--runs", "tracking/kalman"]) == 2
    one_line_error(capsys, "unknown filter")


def test_compare_out_file_refused_before_any_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr("vinerow.sim.scenarios.run_scenario", no_run)
    f = tmp_path / "afile"
    f.write_text("x")
    assert main(["compare", "--scenarios", "straight", "--out", str(f)]) == 2
    one_line_error(capsys, "--out", "not a folder")


# ---- odom and terra: --plot is checked first ---------------------------------------------------------------

def test_odom_bad_plot_refused_before_reading(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "enc.csv"
    log.write_text("stamp,RL,RR,FR,FL,mode,steer\n0,0,0,0,0,2wd,0\n1,100,100,100,100,2wd,0\n")
    monkeypatch.setattr("vinerow.cli.odom.odometry_from_bytes", no_run)
    assert main(["odom", str(log), "--plot", str(tmp_path / "path.foo")]) == 2
    one_line_error(capsys, "--plot", "unknown image format")
    assert main(["odom", str(log), "--plot", str(tmp_path / "nodir" / "path.png")]) == 2
    one_line_error(capsys, "--plot", "does not exist")
    assert main(["odom", str(log), "--plot", str(tmp_path)]) == 2
    one_line_error(capsys, "--plot")


def test_terra_bad_plot_refused_before_the_model(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*TERRA, "--plot", str(tmp_path / "curves")]) == 2
    one_line_error(capsys, "--plot", "no extension")
    assert not (tmp_path / "curves").exists()


def test_terra_density_only_with_custom_soil(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*TERRA, "--density", "1800"]) == 2
    one_line_error(capsys, "--density", "--soil-params")
    assert main(["terra", "--soil-params", "0.7,5.27,1515.04,1.72,29,0.025", "--radius", "0.13", "--width", "0.2",
                 "--load", "147", "--slip", "0.2", "--density", "1800", "--json"]) == 0
    capsys.readouterr()


# ---- stdout failures ---------------------------------------------------------------------------------------

class _FailingStdout(io.StringIO):
    def __init__(self, exc: OSError) -> None:
        super().__init__()
        self.exc = exc

    def write(self, s: str) -> int:
        raise self.exc


def test_disk_full_on_stdout_is_one_line_status_1(monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(sys, "stdout", _FailingStdout(OSError(28, "No space left on device")))
    assert main(["ros", "urdf"]) == 1
    one_line_error(capsys, "No space left on device")


def test_broken_pipe_is_quiet_status_0(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(sys, "stdout", _FailingStdout(BrokenPipeError(32, "Broken pipe")))
    assert main(["ros", "urdf"]) == 0
    assert capsys.readouterr().err == ""


def test_pipe_into_head_exits_0_without_traceback() -> None:
    proc = subprocess.run(f"'{sys.executable}' -m vinerow ros urdf | head -c 10", shell=True, cwd=ROOT,
                          capture_output=True, text=True, check=False, timeout=120)
    assert proc.returncode == 0
    assert "Traceback" not in proc.stderr
    assert "Exception ignored" not in proc.stderr


# ---- plane with several files --------------------------------------------------------------------------------

def test_plane_several_files_one_json_object_and_no_file_lost(tmp_path: Path, shared_data: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    pcd = shared_data / SAC
    bad = tmp_path / "garbled.pcd"
    bad.write_text("not a pcd\n")
    assert main(["plane", str(pcd), str(bad), str(pcd), "--json"]) == 2
    cap = capsys.readouterr()
    assert cap.out.count("\n") == 1
    import json

    res = json.loads(cap.out)
    assert res["failed"] == 1
    files = res["files"]
    assert [f["file"] for f in files] == [str(pcd), str(bad), str(pcd)]
    assert files[0]["inliers"] > 0
    assert files[2]["inliers"] == files[0]["inliers"]
    assert files[1]["normal"] is None
    assert "DATA" in files[1]["error"]
    assert set(files[0]) == {"file", "normal", "offset", "inliers", "points", "ms"}
    assert cap.err.count("\n") == 1
    assert "garbled.pcd" in cap.err


def test_plane_several_good_files_summaries(shared_data: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pcd = shared_data / SAC
    assert main(["plane", str(pcd), str(pcd)]) == 0
    assert capsys.readouterr().out.count("plane n =") == 2


# ---- ros: no master is one line, not a hang or a traceback ---------------------------------------------------

@pytest.mark.parametrize("argv", [["ros", "plane", "__master:=http://127.0.0.1:9"], ["ros", "up"], ["sim", "--ros"]])
def test_ros_without_master_is_one_line(argv: list[str], monkeypatch: pytest.MonkeyPatch,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("ROS_MASTER_URI", "http://127.0.0.1:9")  # the discard port: nothing answers
    assert main(argv) == 2
    one_line_error(capsys, "no ROS master at http://127.0.0.1:9", "roscore")


def test_compare_ctrl_c_keeps_the_runs_done(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    import vinerow.cli.compare as compare

    real = compare._row
    calls = []

    def interrupted_second(*args: Any, **kwargs: Any) -> Any:  # Ctrl-C in the client as the second run comes in
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(compare, "_row", interrupted_second)
    out = tmp_path / "cmp"
    assert main(["compare", "--scenarios", "straight", "--runs", "tracking/cv", "thesis/thesis", "--max-time", "1",
                 "--workers", "1", "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert "1 of 2 runs done" in err
    assert "interrupted" in err
    assert (out / "compare.csv").read_text().count("\n") >= 2  # header and the finished run


def test_speed_above_the_vehicle_limit_is_a_warning_on_stderr(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", "--scenario", "straight", "--controller", "tracking", "--speed", "3", "--max-time", "0.5",
                 "--json"]) == 0
    cap = capsys.readouterr()
    assert cap.out.count("\n") == 1  # the JSON object alone on stdout
    assert "warning: --speed 3 m/s is above the robot's top speed 1 m/s" in cap.err
    assert main(["sim", "--scenario", "straight", "--controller", "tracking", "--speed", "0.8", "--max-time", "0.5",
                 "--json"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_odom_reads_a_spreadsheet_csv_with_bom_and_crlf(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "enc.csv"
    log.write_bytes(b"\xef\xbb\xbfstamp,RL,RR,FR,FL,mode,steer\r\n0,0,0,0,0,2wd,0\r\n1,100,100,100,100,2wd,0\r\n")
    assert main(["odom", str(log), "--json"]) == 0
    import json

    res = json.loads(capsys.readouterr().out)
    assert res["skipped"] == 0
    assert res["x"] > 0


def test_odom_binary_file_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "enc.csv"
    log.write_bytes(bytes(range(128, 256)))
    assert main(["odom", str(log)]) == 2
    one_line_error(capsys, "cannot read")


def test_ctrl_c_during_sim_is_one_line_status_130(tmp_path: Path) -> None:
    import signal
    import time

    proc = subprocess.Popen(  # SIGINT restored: a shell's background job would have it ignored
        [sys.executable, "-m", "vinerow", "sim", "--scenario", "straight", "--out", str(tmp_path / "run")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 120
    assert proc.stderr is not None
    while b"simulating" not in proc.stderr.read1(4096) and time.monotonic() < deadline:  # the run has started
        pass
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130
    assert b"Traceback" not in err
    assert err.strip().splitlines()[-1] == b"vinerow sim: interrupted"
    assert out == b""


def test_ros_without_a_node_says_what_to_run(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["ros"]) == 2
    line = one_line_error(capsys, "say what to run", "plane", "urdf")
    assert "ros_args" not in line


# ---- a missing command module is an error, not a silently absent command ------------------------------------


def test_a_missing_command_module_is_an_error(monkeypatch: pytest.MonkeyPatch) -> None:
    import vinerow.cli as cli

    monkeypatch.setattr(cli, "COMMANDS", (*cli.COMMANDS, "nosuchcommand"))
    with pytest.raises(ImportError, match=r"the command module vinerow\.cli\.nosuchcommand is missing"):
        cli.build_parser()


def test_every_listed_command_module_registers_its_command() -> None:
    import vinerow.cli as cli

    parser = cli.build_parser()
    (sub,) = [a for a in parser._actions if a.dest == "command"]
    assert tuple(sub.choices) == cli.COMMANDS  # type: ignore[arg-type]
