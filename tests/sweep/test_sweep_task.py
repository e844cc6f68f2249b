"""The per-run function: run_scenario's run when only camera/world fields change, the same run built with
loop/pipeline overrides, and the record of a run that raised."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from vinerow.errors import SimulationError
from vinerow.sim.scenarios import build_pipeline, get_scenario, run_scenario
from vinerow.sim.world import World
from vinerow.sweep import run_task, simulate
from vinerow.sweep.task import _pipeline_config

CLOCK_KEYS = ("wall_time_s", "realtime_factor")


def _same(a: dict[str, Any], b: dict[str, Any]) -> None:
    strip = lambda m: {k: v for k, v in m.items() if k not in CLOCK_KEYS}  # noqa: E731
    assert strip(a) == strip(b)


@pytest.mark.parametrize("scenario", ["straight", "block"])
def test_overrides_at_their_defaults_give_run_scenarios_run(scenario: str) -> None:
    reference = run_scenario(scenario, 3, max_time_s=1.0).metrics
    built = simulate({"scenario": scenario, "seed": 3, "max_time_s": 1.0, "loop.physics_hz": 100.0,
                      "pipeline.min_inliers": 200})  # takes the path that builds the run itself
    _same(built, reference)


def test_a_loop_override_changes_the_run() -> None:
    truth = simulate({"scenario": "straight", "seed": 0, "max_time_s": 1.0, "loop.odometry": "truth"})
    assert truth["odometry"] == "truth"
    assert truth["sim_time_s"] == pytest.approx(1.0, abs=0.05)


def test_pipeline_tracking_override_reaches_the_missions_tracking() -> None:
    sc = get_scenario("block")
    world = World.from_spec(sc.world(0))
    built = build_pipeline("tracking", "cv", None, world, np.random.default_rng(0), mission=True).config
    cfg = _pipeline_config(built, {"pipeline.tracking.speed_mps": 0.25})
    assert cfg.tracking.speed_mps == 0.25
    assert cfg.mission.tracking.speed_mps == 0.25
    assert cfg.mission.plan == built.mission.plan


def _raises_vinerow(params: dict[str, Any]) -> dict[str, Any]:
    raise SimulationError("diverged\nbadly")


def _raises_other(params: dict[str, Any]) -> dict[str, Any]:
    raise RuntimeError("bug")


def test_run_task_records_a_vinerow_error_and_lets_others_through_for_retries() -> None:
    record = run_task(_raises_vinerow, {"seed": 0})
    assert record["status"] == "failed"
    assert record["error"] == "SimulationError: diverged badly"
    assert record["wall_s"] >= 0
    assert record["cpu_s"] >= 0
    assert record["metrics"] is None
    with pytest.raises(RuntimeError, match="bug"):
        run_task(_raises_other, {"seed": 0})
    ok = run_task(lambda p: {"x": np.float64(np.nan), "n": np.int64(2)}, {"seed": 0})
    assert ok["metrics"] == {"x": None, "n": 2}
    assert ok["status"] == "ok"


def test_run_scenarios_hooks_get_the_configs_it_built_and_run_what_they_return() -> None:
    from dataclasses import replace

    seen: dict[str, Any] = {}

    def edit_pipeline(cfg: Any) -> Any:
        seen["pipeline"] = cfg
        return cfg

    def edit_loop(cfg: Any) -> Any:
        seen["loop"] = cfg
        return replace(cfg, odometry="truth")

    res = run_scenario("straight", 1, controller="tracking", filter_name="cv", speed_mps=0.4, max_time_s=0.5,
                       edit_pipeline=edit_pipeline, edit_loop=edit_loop)
    assert seen["pipeline"].tracking.speed_mps == 0.4
    assert seen["pipeline"].filter == "cv"
    assert seen["loop"].max_time_s == 0.5
    assert seen["loop"].odometry != "truth"
    assert res.metrics["odometry"] == "truth"
