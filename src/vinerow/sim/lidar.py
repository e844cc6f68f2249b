"""A 2D laser scanner like the thesis's Gazebo hokuyo (ch. 3.3.1: 180 degrees; issue 5: 720 beams).

``Lidar.scan(world, pose, rng)`` returns the ranges (m) of one scan in the
order of a ROS ``LaserScan`` (from ``angle_min`` counter-clockwise), ``inf``
where a beam hits nothing within ``range_max_m``.  The beams are horizontal
at ``height_m`` above the ground and hit the canopy (where it has leaves at
that height, with the same leaf texture and holes the camera sees), posts
and trunks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vinerow.errors import ConfigError
from vinerow.records import FloatArray, Pose2D
from vinerow.sim import _raycast
from vinerow.sim.camera import world_segments
from vinerow.sim.world import World


@dataclass(frozen=True)
class LidarConfig:
    """The thesis's Gazebo laser (``gazebo_ros_head_hokuyo_controller`` on ``/m2wr/laser/scan``, ch. 3.3.1, B.1).

    The thesis prints the robot's xacro (Appendix A) but not the ``m2wr.gazebo``
    file with the sensor block; 180 degrees is in ch. 3.3.1, 720 beams in
    issue 5; range limits, noise and rate are those of the public m2wr
    tutorial model the thesis's robot is named after (assumed).
    """

    beams: int = 720  # issue 5: 720 beams over 180 degrees
    angle_min_rad: float = -math.pi / 2  # ch. 3.3.1: "at an angle of 180 degrees"
    angle_max_rad: float = math.pi / 2
    range_min_m: float = 0.10  # assumed (m2wr tutorial)
    range_max_m: float = 30.0  # assumed (m2wr tutorial)
    noise_std_m: float = 0.01  # assumed (m2wr tutorial: gaussian stddev 0.01)
    rate_hz: float = 20.0  # issue 5: the wall follower runs at 20 Hz
    x_m: float = 0.0  # laser position in base_link
    y_m: float = 0.0
    height_m: float = 0.8  # above ground: at canopy height (vinerow's choice; the thesis world has walls)

    def __post_init__(self) -> None:
        if self.beams < 1:
            raise ConfigError(f"LidarConfig.beams must be >= 1, got {self.beams}")
        if not self.angle_min_rad < self.angle_max_rad:
            raise ConfigError("LidarConfig.angle_min_rad must be below angle_max_rad")
        if not 0 <= self.range_min_m < self.range_max_m:
            raise ConfigError("LidarConfig ranges must satisfy 0 <= range_min_m < range_max_m")
        if self.noise_std_m < 0 or self.rate_hz <= 0 or self.height_m <= 0:
            raise ConfigError("LidarConfig.noise_std_m must be >= 0, rate_hz and height_m positive")

    @property
    def angles_rad(self) -> FloatArray:
        return np.linspace(self.angle_min_rad, self.angle_max_rad, self.beams)


class Lidar:
    def __init__(self, config: LidarConfig = LidarConfig()) -> None:
        self.config = config
        self._angles = config.angles_rad

    def scan(self, world: World, pose: Pose2D, rng: np.random.Generator | None = None) -> FloatArray:
        cfg = self.config
        c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
        px = pose.x_m + c * cfg.x_m - s * cfg.y_m
        py = pose.y_m + s * cfg.x_m + c * cfg.y_m
        segs, circles = world_segments(world)
        out = np.empty(cfg.beams)
        _raycast.cast_beams(px, py, cfg.height_m, np.ascontiguousarray(self._angles + pose.yaw_rad),
                            cfg.range_max_m, segs, circles, world.texture, 1.0 / world.texture_cell_m, out)
        if rng is not None and cfg.noise_std_m > 0:
            out = out + rng.normal(0.0, cfg.noise_std_m, size=out.shape)
        out[(out < cfg.range_min_m) | (out > cfg.range_max_m)] = math.inf
        return out
