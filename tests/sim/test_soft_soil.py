"""Soft-soil scenarios in closed loop and the torque distribution experiment (issue 6, docs/soft-soil.md)."""

from __future__ import annotations

import pytest

from soil_study import (
    THESIS,
    SoilCase,
    TorqueDrive,
    format_rows,
    run_soil_case,
    summarize_table,
    torque_distribution_run,
)
from vinerow.errors import ConfigError
from vinerow.sim.camera import CameraConfig
from vinerow.sim.loop import soil_lookup
from vinerow.sim.scenarios import SCENARIOS, get_scenario
from vinerow.sim.scenarios.soil import soft_block_spec
from vinerow.sim.world import World, block_spec
from vinerow.terramechanics.soils import get_soil

CAM = CameraConfig(width_px=128, height_px=96)  # low resolution: the row's plane is still found


def test_soft_scenarios_are_registered_with_firm_headlands_and_wet_patches() -> None:
    assert {"soft", "soft-sand"} <= set(SCENARIOS)
    world = World.from_spec(get_scenario("soft").world(0))
    assert world.soil_at(10.0, 1.5) in ("clayey soil", "wet clayey soil")  # inter-row
    assert world.soil_at(-3.0, 1.0) == "firm"  # headland
    assert world.soil_at(31.0, 1.0) == "firm"
    names = [r.soil for r in world.spec.soil_regions]
    assert names[0] == "clayey soil"
    assert names.count("wet clayey soil") >= 5
    soil_at = soil_lookup(world)
    assert soil_at is not None
    assert soil_at(-3.0, 1.0) is None
    assert soil_at(10.0, 1.5).name in ("clayey soil", "wet clayey soil")
    # same seed, same world; another seed moves the patches
    assert soft_block_spec(1) == soft_block_spec(1)
    assert soft_block_spec(1).soil_regions != soft_block_spec(2).soil_regions
    sand = World.from_spec(get_scenario("soft-sand").world(0))
    assert sand.soil_at(10.0, 2.4) in ("sandy loam", "wet sandy loam")


@pytest.fixture(scope="module")
def runs() -> dict[str, dict]:  # type: ignore[type-arg]
    firm = run_soil_case(THESIS, block_spec(seed=0, length_m=8.0), 0, CAM, max_time_s=60.0)
    soft = run_soil_case(THESIS, soft_block_spec(0, length_m=8.0), 0, CAM, max_time_s=60.0)
    large = run_soil_case(SoilCase("large", wheel_radius_m=0.2, wheel_width_m=0.2), soft_block_spec(0, length_m=8.0),
                          0, CAM, max_time_s=60.0)
    return {"firm": firm, "soft": soft, "large": large}


def test_thesis_robot_cannot_hold_the_row_on_soft_soil(runs: dict[str, dict]) -> None:  # type: ignore[type-arg]
    firm, soft = runs["firm"], runs["soft"]
    assert firm["completed"]
    assert firm["mean_slip"] == 0.0
    assert not soft["completed"]
    assert soft["row_fraction"] < 0.6 * firm["row_fraction"]
    assert soft["mean_slip"] > 0.5
    assert soft["stuck_s"] > firm["stuck_s"]


def test_wider_larger_wheels_slip_and_sink_less_and_get_further(runs: dict[str, dict]) -> None:  # type: ignore[type-arg]
    soft, large = runs["soft"], runs["large"]
    assert large["mean_slip"] < soft["mean_slip"]
    assert large["max_sinkage_m"] < soft["max_sinkage_m"]
    assert large["row_fraction"] > soft["row_fraction"]
    table = summarize_table([soft, large])
    assert [r["case"] for r in table] == [THESIS.label, "large"]
    text = format_rows(table, ["case", "row_fraction", "mean_slip"])
    assert text.count("\n") == 3


SPLIT = [get_soil("clayey soil"), get_soil("sandy loam"), get_soil("sandy loam"), get_soil("clayey soil")]


@pytest.mark.parametrize("tow_n", [10.0, 25.0])
def test_slip_aware_torque_distribution_beats_equal_torques(tow_n: float) -> None:
    equal = torque_distribution_run("equal", SPLIT, tow_n=tow_n)
    for strategy in ("slip_feedback", "min_power"):
        aware = torque_distribution_run(strategy, SPLIT, tow_n=tow_n)
        assert aware.distance_m >= 10.0
        assert abs(aware.mean_speed_mps - equal.mean_speed_mps) < 0.01
        assert aware.mean_slip < equal.mean_slip
        assert aware.energy_per_m_j < equal.energy_per_m_j


def test_equal_torques_on_equal_soils_are_already_optimal() -> None:
    same = [get_soil("sandy loam")] * 4
    equal = torque_distribution_run("equal", same, distance_m=4.0)
    best = torque_distribution_run("min_power", same, distance_m=4.0)
    assert best.mean_slip == pytest.approx(equal.mean_slip, abs=0.01)
    assert best.energy_per_m_j == pytest.approx(equal.energy_per_m_j, rel=0.03)


def test_bad_experiment_inputs() -> None:
    with pytest.raises(ConfigError):
        torque_distribution_run("greedy", SPLIT)
    with pytest.raises(ConfigError):
        TorqueDrive(THESIS_GEOMETRY, SPLIT[:3], [147.0] * 3)


from vinerow.config import RobotGeometry  # noqa: E402

THESIS_GEOMETRY = RobotGeometry()
