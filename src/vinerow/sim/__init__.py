"""vinerow.sim: the built-in simulator: vineyard worlds (:func:`load_world`, :func:`block_spec`), the
D435 depth camera and laser models, the robot's dynamics on firm and soft soil, the closed loop and the
named scenarios (:func:`run_scenario`), and the metrics against ground truth.

The world and the ground truth stay here: the robot's side (pipeline,
filters, controllers) sees only simulated sensors.  Lazy imports.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vinerow import lazy_exports

if TYPE_CHECKING:
    from vinerow.sim.camera import CameraConfig, DepthCamera
    from vinerow.sim.lidar import Lidar, LidarConfig
    from vinerow.sim.loop import LoopConfig, SimResult, run_closed_loop
    from vinerow.sim.metrics import metrics_table
    from vinerow.sim.robot import SimRobot, SimRobotConfig
    from vinerow.sim.scenarios import COMPARE_SUITE, Scenario, get_scenario, run_scenario
    from vinerow.sim.synthetic import DepthIntrinsics, SyntheticFrame, synthetic_wall_frame
    from vinerow.sim.world import World, WorldSpec, block_spec, load_world, spec_from_dict, spec_to_dict, world_to_json

_EXPORTS = {
    "World": "vinerow.sim.world",
    "WorldSpec": "vinerow.sim.world",
    "block_spec": "vinerow.sim.world",
    "load_world": "vinerow.sim.world",
    "spec_from_dict": "vinerow.sim.world",
    "spec_to_dict": "vinerow.sim.world",
    "world_to_json": "vinerow.sim.world",
    "COMPARE_SUITE": "vinerow.sim.scenarios",
    "Scenario": "vinerow.sim.scenarios",
    "get_scenario": "vinerow.sim.scenarios",
    "run_scenario": "vinerow.sim.scenarios",
    "LoopConfig": "vinerow.sim.loop",
    "SimResult": "vinerow.sim.loop",
    "run_closed_loop": "vinerow.sim.loop",
    "SimRobot": "vinerow.sim.robot",
    "SimRobotConfig": "vinerow.sim.robot",
    "CameraConfig": "vinerow.sim.camera",
    "DepthCamera": "vinerow.sim.camera",
    "Lidar": "vinerow.sim.lidar",
    "LidarConfig": "vinerow.sim.lidar",
    "DepthIntrinsics": "vinerow.sim.synthetic",
    "SyntheticFrame": "vinerow.sim.synthetic",
    "synthetic_wall_frame": "vinerow.sim.synthetic",
    "metrics_table": "vinerow.sim.metrics",
}
__all__ = [
    "COMPARE_SUITE",
    "CameraConfig",
    "DepthCamera",
    "DepthIntrinsics",
    "Lidar",
    "LidarConfig",
    "LoopConfig",
    "Scenario",
    "SimResult",
    "SimRobot",
    "SimRobotConfig",
    "SyntheticFrame",
    "World",
    "WorldSpec",
    "block_spec",
    "get_scenario",
    "load_world",
    "metrics_table",
    "run_closed_loop",
    "run_scenario",
    "spec_from_dict",
    "spec_to_dict",
    "synthetic_wall_frame",
    "world_to_json",
]
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
