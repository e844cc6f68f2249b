"""Row anchoring: the map-from-odometry correction that keeps a mission's row sides where the camera sees them.

Odometry drifts sideways with its yaw error (1.2 m over a 250 m row in the
simulator, enough to turn into the next row's canopy).  While the robot
follows a face line (the mission's: a straight fit through the last metres
of the line it learned from the camera), the camera measures two things
about the robot in the map: its yaw relative to the line (the estimate's heading) and its
signed offset from the line (``+d`` for a wall on the right, ``-d`` on the
left, positive to the left of the driving direction).  :class:`RowAnchoring`
keeps a rigid correction ``pose_map = R(theta) p_odom + t``,
``yaw_map = yaw_odom + theta`` and pulls it towards those measurements by
``alpha = moved / length_m`` per step; the rotation turns about the robot's
position, so correcting the yaw does not move the robot.

The face line is anything with ``heading_rad``, ``left``, ``wall_side`` and
``offset_m(x, y)`` (``control.rows.RowSide`` is one; estimation may not
import control).  It never sees the simulator's faces: only the lines the
mission measured.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from vinerow.checks import check_optional_positive
from vinerow.records import FloatArray, Pose2D, RowEstimate, wall_side_sign


class FaceLine(Protocol):
    """A canopy face line to drive along, as the mission measured it (``control.rows.RowSide``)."""

    @property
    def wall_side(self) -> str: ...

    @property
    def heading_rad(self) -> float: ...

    @property
    def left(self) -> FloatArray: ...

    def offset_m(self, x_m: float, y_m: float) -> float: ...


class RowAnchoring:
    """The map-from-odometry correction, pulled towards the camera's view of a mapped face line.

    ``length_m``: the correction follows the measurement over this much
    travel (None: off, the correction stays the identity).
    """

    def __init__(self, length_m: float | None = 10.0) -> None:
        self.length_m = check_optional_positive(length_m, "RowAnchoring.length_m")
        self.reset()

    def reset(self) -> None:
        """Back to the identity correction."""
        self.theta_rad = 0.0
        self._t = np.zeros(2)

    @property
    def correction(self) -> Pose2D:
        """The correction applied so far, as ``(x, y, yaw)`` of the odometry origin in the map."""
        return Pose2D(float(self._t[0]), float(self._t[1]), self.theta_rad)

    def to_map(self, pose: Pose2D) -> Pose2D:
        """An odometry pose in the map frame."""
        c, sn = math.cos(self.theta_rad), math.sin(self.theta_rad)
        x = c * pose.x_m - sn * pose.y_m + float(self._t[0])
        y = sn * pose.x_m + c * pose.y_m + float(self._t[1])
        return Pose2D(x, y, math.remainder(pose.yaw_rad + self.theta_rad, math.tau))

    def observe(self, pose_map: Pose2D, line: FaceLine, estimate: RowEstimate | None, moved_m: float) -> None:
        """Blend in what a measured ``estimate`` says about ``pose_map`` (the robot in the map) after ``moved_m``.

        Nothing happens when anchoring is off, the estimate is missing or not measured, or the robot did not move.
        """
        length = self.length_m
        if length is None or estimate is None or not estimate.measured or moved_m <= 0:
            return
        alpha = min(1.0, moved_m / length)
        yaw_obs = line.heading_rad + math.radians(estimate.heading_deg)
        d_theta = alpha * math.remainder(yaw_obs - pose_map.yaw_rad, math.tau)
        left = line.left
        p = np.array([pose_map.x_m, pose_map.y_m])
        lat_pred = line.offset_m(pose_map.x_m, pose_map.y_m)
        lat_obs = wall_side_sign(line.wall_side) * estimate.distance_m
        d_lat = alpha * (lat_obs - lat_pred)
        c, sn = math.cos(d_theta), math.sin(d_theta)
        rot = np.array([[c, -sn], [sn, c]])
        # every map point q moves to rot (q - p) + p + d_lat left: compose that into the correction
        self.theta_rad = math.remainder(self.theta_rad + d_theta, math.tau)
        self._t = rot @ (self._t - p) + p + d_lat * left
