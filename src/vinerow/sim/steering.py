"""The simulated robot's steering: the mode its wheels are in, the change between modes, the Ackermann angle.

A mode change turns the four wheels linearly from their angles to the new
mode's straight-ahead angles over ``mode_change_s`` (the robot stands still
meanwhile; :class:`~vinerow.sim.robot.SimRobot` brakes first).  In a mode the
steering angle (2wd / 4wd: the inner front wheel, the others set by the
Ackermann linkage) moves towards the command at ``steer_rate_radps``; side
and circ have no steering angle.
"""

from __future__ import annotations

import math

import numpy as np

from vinerow.config import RobotGeometry
from vinerow.records import FloatArray, SteeringMode
from vinerow.vehicle.kinematics import clip_steer, steer_limit_rad, wheel_angles

STEERED_MODES = (SteeringMode.TWO_WD, SteeringMode.FOUR_WD)


def toward(value: float, target: float, step: float) -> float:
    """``value`` moved by at most ``step`` towards ``target``."""
    if abs(target - value) <= step:
        return target
    return value + math.copysign(step, target - value)


class SteeringMechanism:
    """The wheel angles of the four steered wheels, starting straight in 2wd."""

    def __init__(self, geometry: RobotGeometry, mode_change_s: float, steer_rate_radps: float) -> None:
        self._g = geometry
        self.mode_change_s = mode_change_s
        self.steer_rate_radps = steer_rate_radps
        self.mode = SteeringMode.TWO_WD  # the mode the wheels are in (the old one while changing)
        self.steer_rad = 0.0  # steering angle reached (inner front wheel)
        self.steer_cmd_rad = 0.0  # the commanded angle, clipped to the lock
        self.angles_rad: FloatArray = np.zeros(4)  # RL, RR, FR, FL
        self._change: tuple[SteeringMode, FloatArray, FloatArray, float] | None = None  # target, from, to, elapsed

    @property
    def changing(self) -> bool:
        """True while the wheels turn into a new mode."""
        return self._change is not None

    @property
    def reported_mode(self) -> SteeringMode:
        """The mode the wheels are in, or the one they are turning into."""
        return self._change[0] if self._change is not None else self.mode

    def start_change(self, target: SteeringMode, dt_s: float) -> None:
        """Begin turning the wheels into ``target`` (steering centred) and advance the change by ``dt_s``."""
        self._change = (target, self.angles_rad.copy(), wheel_angles(target, 0.0, self._g), 0.0)
        self.steer_rad = self.steer_cmd_rad = 0.0
        self.advance_change(dt_s)

    def advance_change(self, dt_s: float) -> None:
        """Turn the wheels for ``dt_s`` more; the mode is reached when ``mode_change_s`` has passed."""
        assert self._change is not None
        target, start, end, elapsed = self._change
        elapsed += dt_s
        total = self.mode_change_s
        frac = 1.0 if total <= 0 or elapsed >= total - 1e-9 else elapsed / total
        self.angles_rad = start + (end - start) * frac
        if frac >= 1.0:
            self.mode = target
            self.angles_rad = end.copy()
            self._change = None
        else:
            self._change = (target, start, end, elapsed)

    def steer(self, steer_rad: float, dt_s: float) -> None:
        """Move the steering angle towards the command for ``dt_s``; every wheel follows the linkage."""
        self.steer_cmd_rad = clip_steer(steer_rad, self._g) if self.mode in STEERED_MODES else 0.0
        self.steer_rad = toward(self.steer_rad, self.steer_cmd_rad, self.steer_rate_radps * dt_s)
        self.angles_rad = wheel_angles(self.mode, self.steer_rad, self._g)

    def steering_word(self, measured_steer: bool = True) -> float:
        """The thesis steering word W: the angle over the lock (2wd / 4wd), -1 in side and circ (B.5).

        ``measured_steer``: the angle reached (a robot with steering-angle feedback); otherwise the
        command, as the thesis logs it, which runs ahead of the wheels while they turn.
        """
        if self.reported_mode not in STEERED_MODES:
            return -1.0
        return (self.steer_rad if measured_steer else self.steer_cmd_rad) / steer_limit_rad(self._g)
