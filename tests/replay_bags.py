"""Bags for the replay tests, built in code: a vine wall, a tilted plane, and what the robot recorded beside them.

* :func:`wall_frames`: a flat wall 0.6 m in front of the camera (60 x 80 points), 30 Hz;
* :func:`tilted_frames`: a plane whose normal is 45 deg from horizontal in base_link (the pipeline's
  ``max_wall_tilt_deg`` is 30): found by RANSAC, rejected as "not a wall";
* :func:`robot_recording`: the decision and cmd_vel topics the ROS motion node publishes
  (``/motion_control/decision``: std_msgs/String JSON; ``/cmd_vel``: geometry_msgs/Twist), from a
  ``RowPipeline`` that had already run on ``warm`` frames before the recording started, as on a robot
  whose bag is started mid-row.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from vinerow.io.bags import write_cloud_bag
from vinerow.io.recorded import RECORDED_CMD_VEL_TOPIC, RECORDED_DECISION_TOPIC
from vinerow.pipeline import PipelineConfig, RowPipeline

SLOPE, D0 = 0.1, 0.6
T0 = 1700000000.0


def wall_cloud(rng: np.random.Generator, h: int = 60, w: int = 80, depth_m: float = D0,
               slope: float = SLOPE) -> np.ndarray:
    """A wall ``z = depth_m + slope * x`` in the camera optical frame (1 mm noise)."""
    x, y = np.meshgrid(np.linspace(-0.35, 0.35, w), np.linspace(-0.5, 0.25, h))
    z = depth_m + slope * x + rng.normal(0.0, 0.001, x.shape)
    return np.stack([x, y, z], axis=-1).astype(np.float32)


def wall_frames(n: int, seed: int = 3, t0: float = T0, **kw: float) -> list[tuple[float, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [(t0 + i / 30.0, wall_cloud(rng, **kw)) for i in range(n)]


# the wall where the thesis controller goes straight: 0.31 m from the camera is 0.6 m (d_des) from base_link
# (the default mount is 0.29 m off the centre line), parallel to the robot
ON_LINE = {"depth_m": 0.31, "slope": 0.0}


def tilted_cloud(rng: np.random.Generator, h: int = 60, w: int = 80) -> np.ndarray:
    """A plane z = 0.6 + y in the optical frame (y is down): its normal is 45 deg from horizontal."""
    x, y = np.meshgrid(np.linspace(-0.3, 0.3, w), np.linspace(-0.25, 0.25, h))
    z = 0.6 + 1.0 * y + rng.normal(0.0, 0.001, x.shape)
    return np.stack([x, y, z], axis=-1).astype(np.float32)


def tilted_frames(n: int, seed: int = 4, t0: float = T0) -> list[tuple[float, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [(t0 + i / 30.0, tilted_cloud(rng)) for i in range(n)]


def robot_recording(frames: list[tuple[float, np.ndarray]], warm: int = 60, seed: int = 0,
                    with_filtered_heading: bool = True) -> dict[str, tuple[str, list[tuple[float, Any]]]]:
    """``write_cloud_bag(extra=...)`` topics: what a robot running since ``warm`` frames before decided (ROS 1 types).

    The robot's pipeline sees the same clouds (it processed ``warm`` copies of the first frame before the
    recording began); each decision is received 5 ms after its frame, its command just before it.
    """
    from rosbags.typesys import Stores, get_typestore

    t = get_typestore(Stores.ROS1_NOETIC).types
    robot = RowPipeline(PipelineConfig(), np.random.default_rng(seed))
    first_stamp, first_points = frames[0]
    for k in range(warm):
        robot.process_cloud(first_points, first_stamp - (warm - k) / 30.0)
    decisions, commands = [], []
    for stamp, points in frames:
        r = robot.process_cloud(points, stamp)
        est, wall, cmd = r.estimate, r.wall, r.command
        body = {"stamp": stamp, "decision": r.decision.value, "reason": r.reason, "error": r.error,
                "distance_m": None if wall is None else wall.distance_m,
                "heading_deg": None if wall is None else wall.heading_deg,
                "filtered_distance_m": None if est is None else est.distance_m,
                "vx": cmd.vx_mps, "vy": cmd.vy_mps, "wz": cmd.wz_radps}
        if with_filtered_heading and est is not None:
            body.update(filtered_heading_deg=est.heading_deg, filtered_distance_rate_mps=est.distance_rate_mps,
                        filtered_heading_rate_degps=est.heading_rate_degps)
        decisions.append((stamp + 0.005, t["std_msgs/msg/String"](data=json.dumps(body))))
        v = t["geometry_msgs/msg/Vector3"]
        twist = t["geometry_msgs/msg/Twist"](linear=v(x=cmd.vx_mps, y=cmd.vy_mps, z=0.0),
                                             angular=v(x=0.0, y=0.0, z=cmd.wz_radps))
        commands.append((stamp + 0.004, twist))
    return {RECORDED_DECISION_TOPIC: ("std_msgs/msg/String", decisions),
            RECORDED_CMD_VEL_TOPIC: ("geometry_msgs/msg/Twist", commands)}


def robot_bag(path: Path, n: int = 20, wall: dict[str, float] | None = None, **kw: Any) -> Path:
    """A bag of ``n`` frames of a wall on the line (``wall``: :func:`wall_cloud`'s options) with the robot's
    recorded decisions and commands."""
    frames = wall_frames(n, **(ON_LINE if wall is None else wall))
    return write_cloud_bag(path, frames, extra=robot_recording(frames, **kw))
