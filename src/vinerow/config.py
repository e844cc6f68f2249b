"""Shared configuration: the thesis robot's geometry and the camera mount.

Module-specific settings live beside the code that uses them, as frozen
dataclasses whose defaults are the thesis values with the listing they come
from in a comment (for example ``perception.plane.PlaneConfig``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vinerow.errors import ConfigError


@dataclass(frozen=True)
class RobotGeometry:
    """The thesis four-wheel-drive, four-wheel-steer robot (chapter 3.3.2, Appendix B.6)."""

    track_m: float = 0.58  # B.6: distance between left and right wheels
    wheelbase_m: float = 0.75  # B.6: distance between front and rear axles
    wheel_radius_m: float = 0.13  # B.6
    wheel_width_m: float = 0.08  # not in the thesis; "too small and thin" (ch. 4.2), assumed
    steering_angle_deg: float = 30.0  # B.6: fixed steering angle of the front (and rear in 4wd) wheels
    ticks_per_turn: int = 4096  # ch. 3.3.2: 1024-count encoder behind a 1:4 gearbox
    mass_kg: float = 60.0  # not in the thesis; assumed for the soil model (about 150 N per wheel)

    def __post_init__(self) -> None:
        for name in ("track_m", "wheelbase_m", "wheel_radius_m", "wheel_width_m", "mass_kg"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"RobotGeometry.{name} must be a positive number, got {value!r}")
        if not 0 < self.steering_angle_deg < 90:
            raise ConfigError(f"RobotGeometry.steering_angle_deg must be in (0, 90), got {self.steering_angle_deg!r}")
        if self.ticks_per_turn <= 0:
            raise ConfigError(f"RobotGeometry.ticks_per_turn must be positive, got {self.ticks_per_turn!r}")

    @property
    def metres_per_tick(self) -> float:
        return 2.0 * math.pi * self.wheel_radius_m / self.ticks_per_turn


# Frame names as the thesis robot publishes them (Appendix B.3, B.4).
CAMERA_FRAME = "LatCam_depth_optical_frame"
BASE_FRAME = "base_link"
ODOM_FRAME = "odom"
MAP_FRAME = "map"  # REP 105 fixed frame: the simulator's ground truth and its vineyard map (docs/architecture.md)


@dataclass(frozen=True)
class CameraMount:
    """Pose of the camera optical frame in base_link: ``p_base = R(q) p_cam + t``.

    The thesis looks the camera up in tf (B.4) but never states the numbers.
    vinerow's default is a D435 looking to the right of the robot (the thesis
    controller's goCloser is ``linear.y = -0.2``, so the wall is on the right),
    optical axes z = -y_base, x = -x_base, y = -z_base, mounted at the right
    edge of the chassis, 0.7 m above base_link.  Quaternion order is ROS's
    (x, y, z, w).
    """

    translation_m: tuple[float, float, float] = (0.0, -0.29, 0.7)
    quaternion_xyzw: tuple[float, float, float, float] = (0.0, 0.7071067811865476, -0.7071067811865476, 0.0)
    camera_frame: str = CAMERA_FRAME
    base_frame: str = BASE_FRAME

    def __post_init__(self) -> None:
        if len(self.translation_m) != 3 or not all(math.isfinite(v) for v in self.translation_m):
            raise ConfigError(f"CameraMount.translation_m must be three finite numbers, got {self.translation_m!r}")
        q = self.quaternion_xyzw
        if len(q) != 4 or not all(math.isfinite(v) for v in q):
            raise ConfigError(f"CameraMount.quaternion_xyzw must be four finite numbers, got {q!r}")
        norm = math.sqrt(sum(v * v for v in q))
        if abs(norm - 1.0) > 1e-3:
            raise ConfigError(f"CameraMount.quaternion_xyzw must be a unit quaternion, its norm is {norm:.6f}")
