"""``vinerow sim`` and ``vinerow compare`` end to end (small worlds, short runs)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from vinerow.cli import main
from vinerow.sim.world import World, block_spec, world_to_json

KEYS = ("sim_time_s", "wall_time_s", "lateral_error_rms_m", "lateral_error_max_m", "heading_error_rms_deg",
        "mode_changes", "collisions", "distance_m")


@pytest.fixture(scope="module")
def world_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("w") / "small.json"
    p.write_text(json.dumps(world_to_json(World.from_spec(block_spec(seed=1, rows=2, length_m=4.0)))))
    return p


def test_sim_json_and_out(world_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    code = main(["sim", "--world", str(world_file), "--controller", "tracking", "--filter", "cv", "--speed", "0.6",
                 "--max-time", "4", "--seed", "2", "--json", "--out", str(out)])
    assert code == 0
    metrics = json.loads(capsys.readouterr().out)
    for key in KEYS:
        assert key in metrics
    assert metrics["seed"] == 2
    assert metrics["controller"] == "tracking"
    for name in ("trajectory.csv", "world.json", "metrics.json", "report.html"):
        assert (out / name).is_file()
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header.startswith("t,x,y,yaw,mode")


def test_sim_table_and_default_out(world_file: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    code = main(["sim", "--world", str(world_file), "--max-time", "2"])
    captured = capsys.readouterr()
    assert code == 0
    assert "lateral_error_rms_m" in captured.out
    assert "vinerow-sim" in captured.out
    assert (tmp_path / "vinerow-sim" / "report.html").is_file()
    assert "simulating" in captured.err  # the progress bar goes to stderr
    assert "chain: tracking/cv" in captured.out  # the default scenario's chain is the best one


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["sim", "--scenario", "moon"], "unknown scenario"),
        (["sim", "--controller", "magic", "--max-time", "1"], "unknown controller"),
        (["sim", "--filter", "magic", "--max-time", "1"], "unknown filter"),
    ],
)
def test_sim_bad_arguments(argv: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_sim_bad_world_names_the_field(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = world_to_json(World.from_spec(block_spec(seed=1, rows=2, length_m=4.0)))
    d["posts"]["radius_m"] = -1
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    assert main(["sim", "--world", str(p)]) == 2
    assert "posts.radius_m" in capsys.readouterr().err


def test_sim_missing_world_file(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["sim", "--world", "/nonexistent/w.json"])
    assert exc.value.code == 2


def test_compare_small(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["compare", "--scenarios", "straight", "--runs", "tracking/cv", "thesis/thesis", "--max-time", "2",
                 "--out", str(tmp_path)])
    captured = capsys.readouterr()
    assert code == 0
    assert "RMS cm" in captured.out
    assert "tracking" in captured.out
    assert (tmp_path / "compare.png").is_file()
    assert main(["compare", "--scenarios", "block"]) == 2


def test_sim_collision_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = world_to_json(World.from_spec(block_spec(seed=1, rows=2, length_m=4.0)))
    d["follow"]["distance_m"] = 0.2  # base_link 0.2 m from the face: the chassis is in the canopy
    p = tmp_path / "tight.json"
    p.write_text(json.dumps(d))
    assert main(["sim", "--world", str(p), "--json", "--max-time", "2"]) == 1
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["collisions"] == 1
    assert metrics["end_reason"] == "collision"


def test_scenario_names_in_the_help_are_the_registry() -> None:
    from vinerow.cli.sim import SCENARIO_NAMES
    from vinerow.sim.scenarios import SCENARIOS

    assert tuple(SCENARIOS) == SCENARIO_NAMES


def test_default_chain_is_named_and_the_bar_has_an_eta(world_file: Path, tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "empty-cache"))  # as on a first run (numba is loaded)
    assert main(["sim", "--world", str(world_file), "--max-time", "1", "--out", str(tmp_path / "o")]) == 0
    captured = capsys.readouterr()
    assert captured.out.splitlines()[0] == ("chain: tracking/cv (tracking controller, constant-velocity Kalman "
                                            "filter with odometry)")
    assert "compiling kernels (first run only, about 20 s)" in captured.err.splitlines()[0]
    assert re.search(r"simulating: 100%.*\d\d:\d\d<\d\d:\d\d", captured.err), captured.err


def test_baseline_prints_both_columns(world_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert main(["sim", "--world", str(world_file), "--max-time", "2", "--baseline", "--no-progress",
                 "--out", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("chain: tracking/cv")
    assert lines[1] == "baseline: thesis/thesis (thesis controller B.4, thesis filter B.7), the thesis reproduced"
    assert lines[2].split() == ["tracking/cv", "baseline", "thesis/thesis"]
    table = lines[3:lines.index("")]
    rows = {line.split()[0]: line.split()[1:] for line in table}
    assert rows["controller"] == ["tracking", "thesis"]
    assert rows["filter"] == ["cv", "thesis"]
    assert len(rows["lateral_error_rms_m"]) == 2
    assert (out / "report.html").is_file()
    assert json.loads((out / "baseline" / "metrics.json").read_text())["controller"] == "thesis"


def test_baseline_json(world_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", "--world", str(world_file), "--max-time", "1", "--baseline", "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert (metrics["controller"], metrics["filter"]) == ("tracking", "cv")
    assert (metrics["baseline"]["controller"], metrics["baseline"]["filter"]) == ("thesis", "thesis")
    assert metrics["baseline"]["seed"] == metrics["seed"]


@pytest.mark.parametrize("argv", [["--scenario", "block"], ["--controller", "mission"]])
def test_baseline_is_refused_for_a_mission(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", *argv, "--baseline"]) == 2
    assert "whole-block mission" in capsys.readouterr().err


def test_two_column_table_formats_as_the_metrics_table() -> None:
    from vinerow.cli.sim import two_column_table
    from vinerow.sim.metrics import metrics_table

    table = two_column_table({"controller": "tracking", "filter": "cv", "rms_m": 0.0051234},
                             {"controller": "thesis", "filter": "thesis", "rms_m": 0.0361, "only_here": 3},
                             metrics_table)
    assert table.splitlines() == [
        "            tracking/cv  baseline thesis/thesis",
        "controller  tracking     thesis",
        "filter      cv           thesis",
        "rms_m       0.005123     0.0361",
        "only_here   -            3",
    ]
