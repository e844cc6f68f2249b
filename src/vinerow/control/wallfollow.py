"""The thesis laser wall follower (Appendix B.1), for the two-wheel Gazebo robot of Appendix A.

B.1 reduces each scan to five region minima (:mod:`vinerow.perception.laser`)
and picks a state from the three front regions with ``d = 1.5 m``
(lines 54-82); a 20 Hz loop (lines 106-118) publishes the state's Twist:

====  ==========================  ==========  =====================================
case  regions closer than d       state       B.1 line
====  ==========================  ==========  =====================================
1     none                        find wall   56-58
2     front                       turn left   59-61
3     fright                      follow      62-64
4     fleft                       find wall   65-67
5     front, fright               turn left   68-70
6     front, fleft                turn left   71-73
7     front, fleft, fright        turn left   74-76
8     fleft, fright               find wall   77-79
====  ==========================  ==========  =====================================

A region exactly at ``d`` matches no case ("unknown case", line 80): the
state is kept.  Speeds: find wall ``linear.x = 0.2, angular.z = 0.3``
(lines 84-88), turn left ``angular.z = -0.3`` (89-93), follow the wall
``linear.x = 0.3`` (94-99).

Signs.  In REP 103 (``angular.z > 0`` turns left) the listing's find wall
curves *left*, away from a wall on the right, and its "turn left" turns
*right*.  The listing only works if positive ``angular.z`` turns its robot
clockwise, which the swapped wheel joints of A.1 would do
(``joint_right_wheel`` sits at ``y = +0.20``, the robot's left, with a
differential-drive plugin mapping its left joint to ``joint_left_wheel``;
that plugin file is not in the thesis).  vinerow's default uses REP 103
signs that do what the states say (find wall curves right towards the wall,
turn left turns left); ``faithful=True`` publishes the listing's numbers.
vinerow also stops when scans stop arriving (the listing keeps publishing
the last state's Twist for ever).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vinerow.checks import check_instance, check_positive
from vinerow.control.interface import ControlInputs, ControlOutput, Regions
from vinerow.control.safety import SafetyConfig, check_stamp
from vinerow.errors import InputError
from vinerow.records import STOP_COMMAND, Decision, StopCause, VelocityCommand

STATE_NAMES = {0: "find the wall", 1: "turn left", 2: "follow the wall"}  # B.1 lines 20-24


@dataclass(frozen=True)
class WallFollowerConfig:
    """B.1's numbers."""

    d_m: float = 1.5  # B.1 line 54
    find_wall_speed_mps: float = 0.2  # B.1 line 86
    find_wall_turn_radps: float = 0.3  # B.1 line 87 (magnitude; sign: see the module docstring)
    turn_left_radps: float = 0.3  # B.1 line 92 (magnitude)
    follow_speed_mps: float = 0.3  # B.1 line 98
    rate_hz: float = 20.0  # B.1 line 107: rospy.Rate(20)
    max_range_m: float = 10.0  # B.1 lines 29-33
    faithful: bool = False  # True: the listing's angular signs and its beam slices
    scan_timeout_s: float = 0.5  # vinerow: stop when no scan arrived for this long

    def __post_init__(self) -> None:
        for name in ("d_m", "find_wall_speed_mps", "find_wall_turn_radps", "turn_left_radps", "follow_speed_mps",
                     "rate_hz", "max_range_m", "scan_timeout_s"):
            check_positive(getattr(self, name), f"WallFollowerConfig.{name}")


def classify(regions: Regions, d_m: float) -> tuple[int | None, str]:
    """B.1 lines 56-82: ``(new state or None for "unknown case", case description)``."""
    front, fleft, fright = regions.front, regions.fleft, regions.fright
    if front > d_m and fleft > d_m and fright > d_m:
        return 0, "case 1 - nothing"
    if front < d_m and fleft > d_m and fright > d_m:
        return 1, "case 2 - front"
    if front > d_m and fleft > d_m and fright < d_m:
        return 2, "case 3 - fright"
    if front > d_m and fleft < d_m and fright > d_m:
        return 0, "case 4 - fleft"
    if front < d_m and fleft > d_m and fright < d_m:
        return 1, "case 5 - front and fright"
    if front < d_m and fleft < d_m and fright > d_m:
        return 1, "case 6 - front and fleft"
    if front < d_m and fleft < d_m and fright < d_m:
        return 1, "case 7 - front and fleft and fright"
    if front > d_m and fleft < d_m and fright < d_m:
        return 0, "case 8 - fleft and fright"
    return None, "unknown case"


class WallFollower:
    """B.1 as an object: :meth:`update_regions` is ``clbk_laser``, :meth:`command` one tick of the 20 Hz loop.

    Feed it ``perception.laser.region_minima(scan.ranges)`` (``pipeline.LaserWallFollower`` does both).  As a
    ``RowController`` (:meth:`step`) it reads only ``ControlInputs.regions`` and the stamp: it sees no camera walls.
    """

    def __init__(self, config: WallFollowerConfig = WallFollowerConfig()) -> None:
        self.config = check_instance(config, "config", WallFollowerConfig)
        self.reset()

    @property
    def safety(self) -> SafetyConfig | None:
        return None  # no camera walls to screen: B.1 works on laser scans

    @property
    def entering(self) -> bool:
        return False

    def reset(self) -> None:
        self.state = 0  # B.1 line 19
        self.case = ""
        self.regions: Regions | None = None
        self._scan_s: float | None = None
        self._last_s: float | None = None

    @property
    def period_s(self) -> float:
        return 1.0 / self.config.rate_hz

    def update_regions(self, regions: Regions, stamp_s: float) -> None:
        """A new scan's region minima: the state change of ``take_action`` (lines 45-82)."""
        stamp = check_stamp(stamp_s, self._last_s)
        self._last_s = stamp
        c = self.config
        values = [regions.right, regions.fright, regions.front, regions.fleft, regions.left]
        if not all(isinstance(v, (int, float)) and not math.isnan(v) and v >= 0 for v in values):
            raise InputError(f"laser region minima must be numbers >= 0, got {values!r}")
        state, case = classify(regions, c.d_m)
        if state is not None:
            self.state = state
        self.regions, self.case, self._scan_s = regions, case, stamp

    def command(self, stamp_s: float) -> ControlOutput:
        """The Twist of the current state (lines 108-118), or stop when scans stopped coming."""
        stamp = check_stamp(stamp_s, self._last_s)
        self._last_s = stamp
        c = self.config
        if self._scan_s is None:
            return ControlOutput(STOP_COMMAND, Decision.STOP, "no laser scan yet", StopCause.SCAN_TIMEOUT)
        age = stamp - self._scan_s
        if age > c.scan_timeout_s:
            return ControlOutput(STOP_COMMAND, Decision.STOP, f"no laser scan for {age:.2f} s: stop",
                                 StopCause.SCAN_TIMEOUT)
        sign = -1.0 if c.faithful else 1.0  # the listing's angular signs are mirrored (module docstring)
        name = STATE_NAMES[self.state]
        if self.state == 0:
            cmd = VelocityCommand(vx_mps=c.find_wall_speed_mps, wz_radps=-sign * c.find_wall_turn_radps)
            decision = Decision.TURN
        elif self.state == 1:
            cmd = VelocityCommand(wz_radps=sign * c.turn_left_radps)
            decision = Decision.LEFT_ROT
        else:
            cmd = VelocityCommand(vx_mps=c.follow_speed_mps)
            decision = Decision.GO_STRAIGHT
        return ControlOutput(cmd, decision, f"wall follower [{self.state}] {name} ({self.case})")

    def step(self, inputs: ControlInputs) -> ControlOutput:
        """New region minima (``inputs.regions``; None when no scan arrived) then the command, at one stamp."""
        if inputs.regions is not None:
            self.update_regions(inputs.regions, inputs.stamp_s)
        return self.command(inputs.stamp_s)
