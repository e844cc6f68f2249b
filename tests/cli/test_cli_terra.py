"""``vinerow terra``: the CLI contract of issue 6."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vinerow.cli import main
from vinerow.terramechanics.soils import get_soil
from vinerow.terramechanics.wheel import WheelModel, equilibrium_slip, wheel_forces

BASE = ["terra", "--radius", "0.13", "--width", "0.08", "--load", "147", "--slip", "0.2"]


def run_json(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict[str, object]:
    assert main(argv) == 0
    out = capsys.readouterr().out
    return json.loads(out)  # type: ignore[no-any-return]


def test_json_has_the_contract_keys_and_matches_the_library(capsys: pytest.CaptureFixture[str]) -> None:
    data = run_json(capsys, [*BASE, "--soil", "sandy loam", "--json"])
    for key in ("sinkage_m", "drawbar_pull_N", "torque_Nm"):
        assert isinstance(data[key], float)
    f = wheel_forces(get_soil("sandy loam"), 0.13, 0.08, 147.0, 0.2)
    assert data["sinkage_m"] == pytest.approx(float(f.sinkage_m))
    assert data["drawbar_pull_N"] == pytest.approx(float(f.drawbar_pull_n))
    assert data["torque_Nm"] == pytest.approx(float(f.torque_nm))
    s_eq, _ = equilibrium_slip(get_soil("sandy loam"), 0.13, 0.08, 147.0)
    assert data["equilibrium_slip"] == pytest.approx(s_eq)


def test_stuck_wheel_is_reported(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*BASE, "--soil", "wet clayey soil"]) == 0
    assert "stuck" in capsys.readouterr().out


def test_soil_params_equal_the_table_soil(capsys: pytest.CaptureFixture[str]) -> None:
    table = run_json(capsys, [*BASE, "--soil", "sandy loam", "--json"])
    custom = run_json(capsys, [*BASE, "--soil-params", "0.7,5.27,1515.04,1.72,29,0.025", "--json"])
    for key in ("sinkage_m", "drawbar_pull_N", "torque_Nm"):
        assert custom[key] == pytest.approx(table[key])


def test_c1_c2_flags_reach_the_model(capsys: pytest.CaptureFixture[str]) -> None:
    data = run_json(capsys, [*BASE, "--soil", "dry sand", "--c1", "0.3", "--c2", "0.2", "--json"])
    f = wheel_forces(get_soil("dry sand"), 0.13, 0.08, 147.0, 0.2, model=WheelModel(c1=0.3, c2=0.2))
    assert data["drawbar_pull_N"] == pytest.approx(float(f.drawbar_pull_n))


def test_text_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*BASE, "--soil", "LETE sand"]) == 0
    out = capsys.readouterr().out
    assert "sinkage" in out
    assert "drawbar pull" in out
    assert "torque" in out


def test_plot_writes_a_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "slip.png"
    data = run_json(capsys, [*BASE, "--soil", "sandy loam", "--plot", str(png), "--json"])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert data["plot"] == str(png)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["terra", "--radius", "0", "--width", "0.08", "--load", "147", "--slip", "0.2", "--soil", "dry sand"],
            "radius",
        ),
        (
            ["terra", "--radius", "0.13", "--width", "-1", "--load", "147", "--slip", "0.2", "--soil", "dry sand"],
            "width",
        ),
        (
            ["terra", "--radius", "0.13", "--width", "0.08", "--load", "0", "--slip", "0.2", "--soil", "dry sand"],
            "load",
        ),
        (
            ["terra", "--radius", "0.13", "--width", "0.08", "--load", "147", "--slip", "1.5", "--soil", "dry sand"],
            "slip",
        ),
        ([*BASE, "--soil", "moon dust"], "unknown soil"),
        ([*BASE, "--soil", "snow"], "cannot carry"),
        ([*BASE, "--soil-params", "0.7,5.27,1515"], "six"),
        ([*BASE, "--soil-params", "0.7,a,1515,1,2,3"], "numbers"),
        ([*BASE, "--soil-params=-0.7,5,1515,1,29,0.02"], "sinkage exponent"),
        ([*BASE, "--soil", "dry sand", "--c1", "0.95"], "c1"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1


def test_plot_into_missing_folder_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*BASE, "--soil", "dry sand", "--plot", str(tmp_path / "nope" / "x.png")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_soil_and_soil_params_are_exclusive_and_one_is_required() -> None:
    with pytest.raises(SystemExit):
        main([*BASE])
    with pytest.raises(SystemExit):
        main([*BASE, "--soil", "dry sand", "--soil-params", "0.7,5.27,1515.04,1.72,29,0.025"])
