"""``vinerow sim --fault``: the option's syntax, one-line errors, and the faults in the metrics."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vinerow.cli import main
from vinerow.sim.world import World, block_spec, world_to_json


@pytest.fixture(scope="module")
def world_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("w") / "small.json"
    p.write_text(json.dumps(world_to_json(World.from_spec(block_spec(seed=1, rows=2, length_m=4.0)))))
    return p


@pytest.mark.parametrize(("fault", "message"), [
    ("camera_lat:3", "fault kind 'camera_lat' is unknown"),
    ("camera_late:3:fast", "PARAM 'fast' is not a number"),
    ("encoder_stuck@XY", "wheel must be one of"),
    ("camera_stop:-2", "start_s must be"),
])
def test_bad_fault_is_refused_in_one_line_before_the_run(fault: str, message: str,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", "--fault", fault, "--json"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err
    assert len(err.splitlines()) == 1


def test_too_many_faults(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", *(["--fault", "none"] * 17), "--json"]) == 2
    assert "at most 16 faults" in capsys.readouterr().err


def test_faults_in_the_metrics(world_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["sim", "--world", str(world_file), "--fault", "camera_stop:0.5", "--fault", "none:0",
                 "--max-time", "2.5", "--json", "--no-progress"])
    assert code == 0
    metrics = json.loads(capsys.readouterr().out)
    stop, none = metrics["faults"]
    assert stop["fault"] == "camera_stop:0.5"
    assert stop["cause"] == "planner_timeout"
    assert stop["detected_after_s"] == pytest.approx(0.5, abs=0.11)
    assert none["fault"] == "none:0"
    assert none["detected"]
