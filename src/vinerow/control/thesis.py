"""The thesis motion controller (Appendix B.4), as a pure object.

B.4 compares the wall distance ``d`` and the x component ``nx`` of the wall
normal in base_link with two hysteresis bands each and publishes one of five
Twists: goStraight (``linear.x = 0.2``), goFurther (``linear.y = 0.2``),
goCloser (``linear.y = -0.2``), rightRot (``angular.z = -0.2``), leftRot
(``angular.z = 0.2``).  :meth:`ThesisController.step` runs the listing's
decision tree (lines 99-160) unchanged, with the flags ``d_flg`` and
``nx_flg`` kept in the object instead of module globals.

Inputs.  The thesis controller ran on the raw wall message; vinerow can also
feed it the filtered estimate.  The filter's angle is B.7's
``atan2(n_x, n_z)`` of the camera-frame normal, in degrees; for the default
right-looking mount (optical ``x = -x_base``, ``z = -y_base``, ``y = -z_base``)
and a vertical wall the camera normal is ``(sin h, 0, cos h)``, so
``nx = n_base_x = -n_cam_x = -sin(h)``: :func:`nx_from_heading`.

Fixes (docs/control.md, "Thesis controller"): the default (``faithful=False``)
turns by the sign of ``nx - nx_des`` (the listing uses the sign of ``nx``,
wrong whenever ``nx_des != 0``), and both modes slow and stop when the wall is
lost, too close or absurd, or an obstacle is reported ahead (the listing kept driving on the last
command).  Which distance is used is the pipeline's choice (perpendicular by
default; B.4's ``|p_base|`` with ``distance_source="thesis"``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from vinerow.checks import check_choice, check_instance
from vinerow.control.interface import ControlInputs, ControlOutput
from vinerow.control.safety import SafetyConfig, Watchdog, distance_heading_danger, obstacle_danger
from vinerow.errors import ConfigError
from vinerow.records import STOP_COMMAND, Decision, DistanceSource, StopCause, VelocityCommand


def nx_from_heading(heading_deg: float) -> float:
    """``nx`` of a vertical wall from the filter's heading (B.7 angle): ``-sin(heading)``."""
    return -math.sin(math.radians(heading_deg))


@dataclass(frozen=True)
class ThesisControllerConfig:
    """The B.4 constants (module globals of the listing) and vinerow's safety limits."""

    d_des_m: float = 0.6  # B.4 line 14
    d_in_m: float = 0.05  # B.4 line 15
    d_out_m: float = 0.1  # B.4 line 16
    nx_des: float = 0.0  # B.4 line 18
    nx_in: float = 0.05  # B.4 line 19
    nx_out: float = 0.15  # B.4 line 20
    straight_speed_mps: float = 0.2  # B.4 line 35: goStraight linear.x = 0.2
    side_speed_mps: float = 0.2  # B.4 lines 47, 51: goFurther / goCloser linear.y = +/-0.2
    rotation_speed_radps: float = 0.2  # B.4 lines 39, 43: rightRot / leftRot angular.z = -/+0.2
    # raw walls: vinerow's distance; THESIS: |p_base| (line 79)
    distance_source: DistanceSource = DistanceSource.PERPENDICULAR
    faithful: bool = False  # True: turn by the sign of nx (lines 150, 157) instead of nx - nx_des
    safety: SafetyConfig = field(default_factory=SafetyConfig)

    def __post_init__(self) -> None:
        for name in ("d_des_m", "d_in_m", "d_out_m", "nx_in", "nx_out", "straight_speed_mps", "side_speed_mps",
                     "rotation_speed_radps"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"ThesisControllerConfig.{name} must be a positive finite number, got {v!r}")
        if not math.isfinite(self.nx_des) or abs(self.nx_des) >= 1:
            raise ConfigError(f"ThesisControllerConfig.nx_des must be in (-1, 1), got {self.nx_des!r}")
        if not self.d_in_m <= self.d_out_m:
            raise ConfigError("ThesisControllerConfig: d_in_m must not exceed d_out_m (hysteresis band)")
        if not self.nx_in <= self.nx_out:
            raise ConfigError("ThesisControllerConfig: nx_in must not exceed nx_out (hysteresis band)")
        check_choice(self.distance_source, "ThesisControllerConfig.distance_source", DistanceSource)
        check_instance(self.safety, "ThesisControllerConfig.safety", SafetyConfig)


class ThesisController:
    """Appendix B.4's hysteresis controller: ``step(ControlInputs) -> ControlOutput`` (a ``RowController``)."""

    entering = False  # no row sides to enter: planes must always cover the view

    def __init__(self, config: ThesisControllerConfig = ThesisControllerConfig()) -> None:
        self.config = check_instance(config, "config", ThesisControllerConfig)
        self.reset()

    @property
    def safety(self) -> SafetyConfig:
        return self.config.safety

    def reset(self) -> None:
        self.d_flg = False  # B.4 line 11
        self.nx_flg = False  # B.4 line 12
        self._watch = Watchdog(self.config.safety)

    # the five motionCommands methods (B.4 lines 34-52); each returns a fresh Twist
    def _command(self, decision: Decision, factor: float = 1.0) -> VelocityCommand:
        c = self.config
        if decision is Decision.GO_STRAIGHT:
            return VelocityCommand(vx_mps=factor * c.straight_speed_mps)
        if decision is Decision.GO_FURTHER:
            return VelocityCommand(vy_mps=factor * c.side_speed_mps)
        if decision is Decision.GO_CLOSER:
            return VelocityCommand(vy_mps=-factor * c.side_speed_mps)
        if decision is Decision.RIGHT_ROT:
            return VelocityCommand(wz_radps=-factor * c.rotation_speed_radps)
        if decision is Decision.LEFT_ROT:
            return VelocityCommand(wz_radps=factor * c.rotation_speed_radps)
        return STOP_COMMAND

    def decide(self, d: float, nx: float) -> tuple[Decision, str]:
        """One pass of B.4 lines 99-160 on ``(d, nx)``; updates ``d_flg`` and ``nx_flg``."""
        c = self.config
        e_nx = abs(nx - c.nx_des)
        turn_sign = nx if c.faithful else nx - c.nx_des
        rot = Decision.RIGHT_ROT if turn_sign < 0 else Decision.LEFT_ROT  # lines 150-153, 157-160
        if e_nx < c.nx_out:  # line 99
            if e_nx < c.nx_in:  # line 100
                self.nx_flg = True  # lines 101-102
                return self._distance_branch(d, "nx within nx_in")
            if self.nx_flg:  # line 126
                return self._distance_branch(d, "nx within nx_out, nx_flg set")
            return rot, f"|nx - nx_des| = {e_nx:.3f} between nx_in and nx_out, nx_flg clear: {rot.value}"
        self.nx_flg = False  # line 155
        return rot, f"|nx - nx_des| = {e_nx:.3f} >= nx_out: {rot.value}"

    def _distance_branch(self, d: float, why: str) -> tuple[Decision, str]:
        """Lines 103-124 (and their copy 127-148)."""
        c = self.config
        e_d = abs(d - c.d_des_m)
        if e_d < c.d_out_m:  # line 103
            if e_d < c.d_in_m:  # line 104
                self.d_flg = True  # lines 105-109 (both arms go straight)
                return Decision.GO_STRAIGHT, f"{why}; |d - d_des| = {e_d:.3f} < d_in: goStraight"
            if self.d_flg:  # line 112
                return Decision.GO_STRAIGHT, f"{why}; |d - d_des| = {e_d:.3f} < d_out, d_flg set: goStraight"
            dec = Decision.GO_FURTHER if d < c.d_des_m - c.d_in_m else Decision.GO_CLOSER  # lines 115-118
            return dec, f"{why}; |d - d_des| = {e_d:.3f} in the d band, d_flg clear: {dec.value}"
        self.d_flg = False  # line 120
        dec = Decision.GO_FURTHER if d < c.d_des_m - c.d_out_m else Decision.GO_CLOSER  # lines 121-124
        return dec, f"{why}; |d - d_des| = {e_d:.3f} >= d_out: {dec.value}"

    def step(self, inputs: ControlInputs) -> ControlOutput:
        """One control step (the pose and laser regions of ``inputs`` are not used).

        Uses the estimate when it is measured; with no estimate, the raw wall
        (as B.4 did); otherwise the frame is "no measurement": goStraight at
        the blind speed factor until the safety limits stop the robot.
        """
        c = self.config
        estimate, wall = inputs.estimate, inputs.wall
        watch = self._watch
        stamp = float(inputs.stamp_s)
        watch.tick(stamp)
        blocked, cause = obstacle_danger(inputs.obstacle_ahead_m, c.safety)
        if cause is not None:
            return self._out(STOP_COMMAND, Decision.STOP, blocked, cause)
        absurd = ""
        if wall is not None:
            reason, stop = watch.screen(wall)
            if stop:
                return self._out(STOP_COMMAND, Decision.STOP, reason, StopCause.TOO_CLOSE)
            absurd = reason
        d = nx = math.nan
        source = ""
        if estimate is not None:
            if estimate.measured and not absurd:
                reason, stop = distance_heading_danger(estimate.distance_m, estimate.heading_deg, c.safety)
                if stop:
                    return self._out(STOP_COMMAND, Decision.STOP, f"filtered {reason}", StopCause.TOO_CLOSE)
                if not reason:
                    d, nx, source = estimate.distance_m, nx_from_heading(estimate.heading_deg), "filtered"
                else:
                    absurd = f"filtered {reason}"
        elif wall is not None and not absurd:
            d = wall.distance_m if c.distance_source == DistanceSource.PERPENDICULAR else wall.thesis_distance_m
            nx, source = wall.nx, "raw"
        if source and math.isfinite(d) and math.isfinite(nx):
            watch.measured(stamp)
            decision, why = self.decide(d, nx)
            return self._out(self._command(decision), decision, f"{source} d = {d:.3f} m, nx = {nx:+.3f}: {why}")
        reason, blind_stop = watch.blind_reason(stamp)
        if absurd:
            reason = f"{absurd}; {reason}"
        if blind_stop is not None:
            return self._out(STOP_COMMAND, Decision.STOP, reason, blind_stop)
        cmd = self._command(Decision.GO_STRAIGHT, c.safety.blind_speed_factor)
        return self._out(cmd, Decision.SLOW, f"{reason} (goStraight at {c.safety.blind_speed_factor:g} x speed)")

    def _out(self, cmd: VelocityCommand, decision: Decision, reason: str,
             cause: StopCause | None = None) -> ControlOutput:
        self._watch.commanded(cmd.vx_mps)
        return ControlOutput(cmd, decision, reason, cause)
