"""Small frozen records shared by every layer.

Each arrow of the pipeline (docs/architecture.md) passes one of these.  They
hold plain floats and small numpy arrays, carry their units and frames in
their field names, and never hold references to ROS, files or the clock.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class WallSide(enum.StrEnum):
    """Which side of the robot the followed wall is on (the camera looks there)."""

    RIGHT = "right"
    LEFT = "left"


def wall_side_sign(wall_side: str) -> float:
    """+1 for a wall on the right, -1 on the left: the sign a move to the robot's left has on the distance to it."""
    return 1.0 if wall_side == WallSide.RIGHT else -1.0


class DistanceSource(enum.StrEnum):
    """Which distance of a :class:`WallMeasurement` the filters and the thesis controller use."""

    PERPENDICULAR = "perpendicular"  # distance_m: vinerow's, at the camera's height
    THESIS = "thesis"  # thesis_distance_m: |p_base| as B.4 line 79 computes it


class ControllerName(enum.StrEnum):
    """The built-in row controllers (``pipeline.CONTROLLERS`` maps each to its factory)."""

    THESIS = "thesis"  # B.4 hysteresis controller
    TRACKING = "tracking"  # continuous tracking controller
    MISSION = "mission"  # tracking + row ends + headland turns over every row side


class FilterName(enum.StrEnum):
    """The built-in row filters (``pipeline.FILTERS`` maps each to its factory)."""

    THESIS = "thesis"  # B.7 Kalman filter
    CV = "cv"  # constant-velocity Kalman filter with a chi-square gate
    NONE = "none"  # raw walls, as B.4


class MissionPhase(enum.StrEnum):
    """Phases of the whole-block mission (``control.rows.Mission``)."""

    ENTER = "enter"  # driving along a side's line by odometry until the camera sees its face
    FOLLOW = "follow"  # the tracking controller follows the face
    TURN = "turn"  # headland turn into the next side
    DONE = "done"  # every side followed
    STOPPED = "stopped"  # a side's face was never found


class StopCause(enum.StrEnum):
    """Why a controller stopped (``ControlOutput.cause``); the human text is in its ``reason``."""

    OBSTACLE = "obstacle"  # the forward sensor sees something closer than the safety limit
    OBSTACLE_SENSOR_INVALID = "obstacle_sensor_invalid"  # the forward sensor reports NaN
    TOO_CLOSE = "too_close"  # a wall (raw or filtered) closer than the safety limit
    NO_MEASUREMENT_YET = "no_measurement_yet"  # never seen the wall: do not start blind
    BLIND_DISTANCE = "blind_distance"  # driven too far without a measurement
    BLIND_TIMEOUT = "blind_timeout"  # too long without a measurement
    SCAN_TIMEOUT = "scan_timeout"  # the laser wall follower got no scan (yet, or for too long)
    SIDE_NOT_FOUND = "side_not_found"  # the mission never saw a row side's face
    MISSION_COMPLETE = "mission_complete"  # every row side followed
    # faults of the robot's own parts (docs/reliability.md, "Faults in the field")
    PLANNER_TIMEOUT = "planner_timeout"  # the arbiter's dead man: no fresh planner command in auto mode
    GAMEPAD_TIMEOUT = "gamepad_timeout"  # the arbiter's dead man: the gamepad went silent
    CAMERA_FROZEN = "camera_frozen"  # the same camera frame again and again
    CAMERA_LATE = "camera_late"  # frames arrive later than the limit after their stamp (late or in bursts)
    CLOCK_JUMP = "clock_jump"  # frame stamps or the arbiter's clock jumped (backwards, or far ahead)
    ENCODER_FAULT = "encoder_fault"  # one wheel's encoder stuck or counting backwards against the other three
    DRIVE_FAULT = "drive_fault"  # one wheel rolls slower (failing drive) or faster (slipping) than the others
    MODE_CHANGE_TIMEOUT = "mode_change_timeout"  # the wheels never reported the new steering mode


class SteeringMode(enum.StrEnum):
    """The four steering modes of the thesis robot (Appendix B.5); values are the state strings it publishes."""

    TWO_WD = "2wd"  # front-wheel steering, rear wheels straight (default)
    FOUR_WD = "4wd"  # front and rear steer in counter-phase
    SIDE = "side"  # all wheels at 90 degrees: crab sideways
    CIRC = "circ"  # wheels tangent to a circle: spin in place

    @classmethod
    def parse(cls, text: str) -> SteeringMode:
        """Mode from its state string ("2wd", "4wd", "side", "circ"); raises ``VehicleError`` otherwise."""
        from vinerow.errors import VehicleError

        try:
            return cls(text.strip().lower())
        except ValueError:
            names = ", ".join(m.value for m in cls)
            raise VehicleError(f"unknown steering mode {text!r}; expected one of {names}") from None


class Decision(enum.StrEnum):
    """Actions of the thesis motion controller (Appendix B.4 method names), plus the safe ones vinerow adds."""

    GO_STRAIGHT = "goStraight"
    GO_CLOSER = "goCloser"
    GO_FURTHER = "goFurther"
    RIGHT_ROT = "rightRot"
    LEFT_ROT = "leftRot"
    TRACK = "track"  # continuous tracking controller steering along the row
    SLOW = "slow"  # no fresh measurement: slowing down
    STOP = "stop"  # stopped: lost row, timeout, obstacle, end of mission
    TURN = "turn"  # headland turn into the next row


@dataclass(frozen=True)
class Plane:
    """A plane ``normal . p + offset_m = 0`` in the frame of the cloud it was fitted to.

    ``normal`` is a unit vector oriented towards the sensor origin, so
    ``offset_m`` is the (positive) distance from the sensor to the plane.
    """

    normal: FloatArray  # (3,) unit vector, towards the sensor
    offset_m: float  # d in n . p + d = 0; distance sensor -> plane
    inliers: int  # points within the threshold of the final plane
    points: int  # finite points considered (after cropping)
    rms_m: float  # RMS point-to-plane distance of the inliers


@dataclass(frozen=True)
class WallMeasurement:
    """The vine wall seen from the robot: one camera frame turned into base_link quantities.

    ``distance_m`` is the horizontal distance from base_link's vertical axis
    to the wall plane, at the camera's height (vinerow's definition; for a
    vertical wall the perpendicular distance from base_link's origin, and
    insensitive to the fitted plane's tilt: geometry.wall_from_plane).  ``thesis_distance_m`` is what
    Appendix B.4 computes, ``|p_base|`` of the plane point closest to the
    camera, which also counts the camera's height and offset (kept for the
    faithful thesis mode; see docs/thesis-fixes.md).  ``nx`` is the x
    component in base_link of the normal pointing away from the camera
    (the thesis controller's input).  ``heading_deg`` is the thesis Kalman
    filter's angle, ``atan2(n_x, n_z)`` of that normal in the camera frame:
    for the default right-looking mount it is the robot's yaw relative to the
    wall, positive when the nose turns away from it.
    """

    stamp_s: float
    distance_m: float
    thesis_distance_m: float
    nx: float
    heading_deg: float
    normal_base: FloatArray  # (3,) unit normal in base_link, pointing away from the camera
    point_base: FloatArray  # (3,) plane point closest to the camera, in base_link
    inliers: int = 0
    rms_m: float = 0.0


@dataclass(frozen=True)
class RowEstimate:
    """Filtered distance and heading to the followed wall, with their rates.

    ``measured`` is False when the estimate is a prediction only (the frame
    gave no plane, or the gate rejected it).
    """

    stamp_s: float
    distance_m: float
    heading_deg: float
    distance_rate_mps: float = 0.0
    heading_rate_degps: float = 0.0
    covariance: FloatArray = field(default_factory=lambda: np.zeros((4, 4)))
    measured: bool = True


@dataclass(frozen=True)
class VelocityCommand:
    """A body-frame velocity command in base_link (REP 103: x forward, y left, z up)."""

    vx_mps: float = 0.0
    vy_mps: float = 0.0
    wz_radps: float = 0.0

    @property
    def is_zero(self) -> bool:
        return self.vx_mps == 0.0 and self.vy_mps == 0.0 and self.wz_radps == 0.0


STOP_COMMAND = VelocityCommand()


@dataclass(frozen=True)
class Pose2D:
    """A planar pose of base_link in a world frame (odom or the simulator's vineyard frame)."""

    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0


@dataclass(frozen=True)
class DriveCommand:
    """What the vehicle layer sends to the robot (real or simulated) each tick.

    ``speed_mps`` is the signed rim speed of the wheels along their rolling
    direction: forward in 2wd/4wd, towards +y (left) in side mode, and
    counter-clockwise about the robot's centre in circ mode.  ``steer_rad``
    is the front-wheel steering angle in 2wd and 4wd (positive turns left;
    the rear wheels take the opposite angle in 4wd), limited to the robot's
    steering angle; ignored in side and circ.  While ``transitioning`` the
    wheels are still turning into ``mode`` and ``speed_mps`` is 0.
    """

    mode: SteeringMode = SteeringMode.TWO_WD
    speed_mps: float = 0.0
    steer_rad: float = 0.0
    transitioning: bool = False
