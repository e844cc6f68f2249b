"""A continuous row-tracking controller: follow the canopy face at a set distance while driving forward.

Not in the thesis (its B.4 controller stops to crab or spin; each switch of
steering mode costs seconds).  This one steers in 2wd (or 4wd) with the
front wheels and never changes mode inside a row.

Model (docs/control.md, "Tracking controller").  With ``e`` the lateral
offset from the desired line (positive to the robot's left), ``psi`` the yaw
relative to the wall (the filter's heading, counter-clockwise positive) and
``s`` the distance travelled, a straight wall gives::

    de/ds = sin(psi),   dpsi/ds = kappa = wz / vx

For a wall on the right ``e = d - d_des``; on the left ``e = d_des - d``.
The law is a nested heading-reference law on curvature, so the path it
drives does not depend on the speed::

    psi_ref = -clip(atan(k_e * e), max_approach)             approach angle
    kappa   = k_psi * (sin(psi_ref) - sin(psi)) - k_i * ∫ e ds
    wz      = vx * clip(kappa, kappa_max),  kappa_max = 1 / (T/2 + L_eff / tan 30°)  (L_eff = L in 2wd, L/2 in 4wd)

Linearised, ``e'' + k_psi e' + k_psi k_e e + k_i ∫e = 0`` in arc length: the
defaults (``k_psi = 4.0 /m``, ``k_e = 1.5 /m``, ``k_i = 0.1 /m²``) give a
natural spatial frequency of about 2.45 /m and damping 0.82 (Routh:
``k_psi² k_e > k_i``); above ``max_bandwidth_radps`` both gains are scaled
down together.  The measurement is extrapolated over ``latency_s`` with the
last command (the vehicle layer's 0.1 s tick and the camera); the integral
runs only while ``|e| < integral_band_m`` and the curvature is not saturated
(no windup while entering a row), and between measurements (gaps of missing
vines) the controller dead-reckons ``e`` and ``psi`` from odometry (or its
own commands), at reduced speed, along the face's remembered direction or a
known row direction (:meth:`TrackingController.set_row_direction`), until
the safety limits stop it.  After a gap both gains may be raised
(``recover_gain``, off by default) while the offset is large; blind for
longer than a gap, it moves away from the face (``search_after_m``): the
side camera cannot see a face that is too close.

One step has three parts, each with a frozen config nested in
:class:`TrackingConfig`: the law (:class:`TrackingLaw`, ``law``), the
re-acquisition gate after a blind stretch (:class:`ReacquisitionGate`,
``reacquire``), and the dead reckoning, recovery and outward search of a
gap (:class:`GapRecovery`, ``gaps``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from vinerow.checks import (
    check_choice,
    check_finite,
    check_in_range,
    check_instance,
    check_optional_positive,
    check_positive,
)
from vinerow.config import RobotGeometry
from vinerow.control.interface import ControlInputs, ControlOutput
from vinerow.control.safety import SafetyConfig, Watchdog, distance_heading_danger, obstacle_danger
from vinerow.errors import ConfigError, InputError
from vinerow.geometry import lateral_step, pose_delta
from vinerow.records import (
    STOP_COMMAND,
    Decision,
    Pose2D,
    SteeringMode,
    StopCause,
    VelocityCommand,
    WallSide,
    wall_side_sign,
)

STEERING_MODES = (SteeringMode.TWO_WD, SteeringMode.FOUR_WD)
Candidate = tuple[str, float, float, float]  # (source, distance_m, heading_deg, distance sigma_m)


def max_curvature_per_m(mode: str, wheelbase_m: float, track_m: float, steering_angle_deg: float) -> float:
    """Largest path curvature of base_link (the wheel centre) at full steering lock.

    The vehicle layer (``vehicle.kinematics``) steers the *inner* front wheel
    to ``delta`` and puts the turn centre ``T/2 + L_eff / tan(delta)`` from the
    centre line, with ``L_eff = L`` in 2wd and ``L/2`` in 4wd: 1/1.589 m in 2wd
    and 1/0.940 m in 4wd for the thesis robot.  (The bicycle model
    ``tan(delta) / L`` ignores the track and overestimates it by 22 %.)
    """
    base = wheelbase_m if mode == SteeringMode.TWO_WD else wheelbase_m / 2.0
    return 1.0 / (track_m / 2.0 + base / math.tan(math.radians(steering_angle_deg)))


def curvature_limit_per_m(mode: str, geometry: RobotGeometry) -> float:
    """:func:`max_curvature_per_m` of a steering mode for a robot's geometry."""
    return max_curvature_per_m(mode, geometry.wheelbase_m, geometry.track_m, geometry.steering_angle_deg)


def _check_all(config: object, names: tuple[str, ...], allow_zero: bool = False) -> None:
    prefix = type(config).__name__
    for name in names:
        check_positive(getattr(config, name), f"{prefix}.{name}", allow_zero=allow_zero)


# --- configs ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrackingLawConfig:
    """The curvature law's gains (vinerow design; docs/control.md, "Tracking controller")."""

    k_psi_per_m: float = 4.0  # heading gain on curvature (1/m)
    k_e_per_m: float = 1.5  # lateral error -> reference heading (1/m)
    # the gains are spatial, so the loop's bandwidth in time is v * k_psi; above max_bandwidth_radps both gains are
    # scaled down together (same damping) so that the vehicle's ~0.15 s of delay and steering rate keep it stable:
    # 4 /m and 1.5 /m at 0.5 m/s, 3 /m and 1.125 /m at 1.0 m/s
    max_bandwidth_radps: float = 3.0
    k_i_per_m2: float = 0.1  # integral of the lateral error over distance (1/m²); 0 disables
    integral_limit_m2: float = 0.5  # |∫e ds| clamp (anti-windup)
    integral_band_m: float = 0.05  # integrate only while |e| is below this (no windup on entry transients)
    max_approach_deg: float = 25.0  # largest reference heading towards the line
    latency_s: float = 0.1  # measurement-to-wheels delay to extrapolate over

    def __post_init__(self) -> None:
        _check_all(self, ("k_psi_per_m", "k_e_per_m", "max_bandwidth_radps", "integral_limit_m2", "integral_band_m"))
        _check_all(self, ("k_i_per_m2", "latency_s"), allow_zero=True)
        check_in_range(self.max_approach_deg, "TrackingLawConfig.max_approach_deg", 0.0, 90.0, low_open=True,
                       high_open=True)


@dataclass(frozen=True)
class ReacquireConfig:
    """Re-acquisition after a gap: after ``after_m`` without a measurement, a plane must agree with dead reckoning.

    Through a gap the camera sees gap edges, trunks and posts that are not the face (docs/control.md, "Gaps").
    """

    after_m: float | None = 0.1  # None: no gate (the mission's choice, docs/control.md "Row ends")
    probation_m: float = 0.3  # planes must agree over this much travel before the state follows them
    window_m: float = 0.10  # |e_measured - e_dead_reckoned| allowed, plus growth per blind metre
    growth: float = 0.08  # per blind metre (the face beyond a gap is often 0.1 m off the face before it)
    window_deg: float = 10.0
    # ... and with the first agreeing plane of the re-acquisition (carried along by dead reckoning)
    consistency_m: float = 0.05
    consistency_deg: float = 6.0

    def __post_init__(self) -> None:
        check_optional_positive(self.after_m, "ReacquireConfig.after_m")
        _check_all(self, ("probation_m", "window_m", "window_deg", "consistency_m", "consistency_deg"))
        _check_all(self, ("growth",), allow_zero=True)


@dataclass(frozen=True)
class GapConfig:
    """Dead reckoning through a gap, recovery after it, and the outward search when blind for longer than one."""

    # heading memory: the wall's direction in the controller's own (odometry or commanded) yaw frame, averaged over
    # this much travel; dead reckoning into a gap starts from it instead of the last, local heading (the face
    # bends near a gap edge: 3 deg off at the last full plane in the gaps scenario, 17 cm after 3 m); 0: off
    heading_memory_m: float = 1.5
    # a known row direction (set_row_direction, the mission's map) replaces the memory in gaps when the two agree
    # within this (a straight row; the face's own bends do not carry into the gap); beyond it the memory is used
    map_heading_gate_deg: float = 3.0
    # recovery after a gap: the face beyond a gap is often 0.1-0.2 m off the dead-reckoned line (the canopy's offset
    # varies on wavelengths >= 4 m); once a measurement is taken after more than recover_after_m blind, both gains
    # are multiplied by up to recover_gain (same damping, recover_gain times the spatial bandwidth) while |e| is above
    # recover_band_m, ramping back to 1 at recover_band_m (no jump); the recovery ends there or after recover_max_m
    recover_after_m: float = 0.5
    recover_gain: float = 1.0  # 1: off (the default law gains are high enough; docs/control.md, "Gaps", 8)
    recover_band_m: tuple[float, float] = (0.02, 0.06)  # |e| where the gain factor is 1 ... recover_gain
    recover_max_m: float = 3.0
    # search outward after a blind stretch longer than a gap: the camera (0.29 m right of base_link, D435 minimum
    # range 0.175 m) sees almost nothing of a face closer than about 0.46 m, so a robot that dead-reckoned too close
    # to the face beyond a gap is blind there, not in a gap; beyond search_after_m blind (a 3 m gap plus about 0.4 m
    # of partial planes at its edges) the dead-reckoned line moves away from the face by search_rate per metre, up to
    # search_max_m; None: off
    search_after_m: float | None = 3.4
    search_rate: float = 0.3
    search_max_m: float = 0.3

    def __post_init__(self) -> None:
        _check_all(self, ("heading_memory_m", "map_heading_gate_deg", "recover_after_m", "recover_max_m",
                          "search_rate", "search_max_m"), allow_zero=True)
        if check_finite(self.recover_gain, "GapConfig.recover_gain") < 1:
            raise ConfigError(f"GapConfig.recover_gain must be a finite number >= 1, got {self.recover_gain!r}")
        band = self.recover_band_m
        if not (isinstance(band, tuple) and len(band) == 2 and all(isinstance(v, (int, float)) for v in band)
                and math.isfinite(band[0]) and math.isfinite(band[1]) and 0 <= band[0] < band[1]):
            raise ConfigError(f"GapConfig.recover_band_m must be (low, high) with 0 <= low < high, got {band!r}")
        check_optional_positive(self.search_after_m, "GapConfig.search_after_m")


@dataclass(frozen=True)
class TrackingConfig:
    """Gains and limits of :class:`TrackingController` (vinerow design, not in the thesis)."""

    d_des_m: float = 0.6  # thesis B.4 line 14: desired distance to the wall
    speed_mps: float = 0.5  # forward speed (issue 5: targets at 0.5 and 1.0 m/s)
    wall_side: WallSide = WallSide.RIGHT  # the default camera mount looks right (config.CameraMount)
    mode: SteeringMode = SteeringMode.TWO_WD  # front-wheel steering; 4wd steers the rear wheels in counter-phase
    geometry: RobotGeometry = field(default_factory=RobotGeometry)  # wheelbase, track and steering lock (B.6)
    law: TrackingLawConfig = field(default_factory=TrackingLawConfig)
    reacquire: ReacquireConfig = field(default_factory=ReacquireConfig)
    gaps: GapConfig = field(default_factory=GapConfig)
    slow_error_m: float = 0.10  # lateral error beyond which the speed falls (halved at twice this)
    slow_sigma_m: float | None = 0.05  # distance std of the estimate beyond which the speed falls; None: ignore
    min_speed_factor: float = 0.3  # the speed never falls below this fraction while tracking
    safety: SafetyConfig = field(default_factory=SafetyConfig)

    def __post_init__(self) -> None:
        _check_all(self, ("d_des_m", "speed_mps", "slow_error_m"))
        check_in_range(self.min_speed_factor, "TrackingConfig.min_speed_factor", 0.0, 1.0, low_open=True)
        check_optional_positive(self.slow_sigma_m, "TrackingConfig.slow_sigma_m")
        check_choice(self.wall_side, "TrackingConfig.wall_side", WallSide)
        check_choice(self.mode, "TrackingConfig.mode", STEERING_MODES)
        for name, kind in (("geometry", RobotGeometry), ("law", TrackingLawConfig), ("reacquire", ReacquireConfig),
                           ("gaps", GapConfig), ("safety", SafetyConfig)):
            check_instance(getattr(self, name), f"TrackingConfig.{name}", kind)

    @property
    def max_curvature_per_m(self) -> float:
        """:func:`max_curvature_per_m` of this mode and geometry (0.629 /m in 2wd, 1.064 /m in 4wd)."""
        return curvature_limit_per_m(self.mode, self.geometry)

    @property
    def side_sign(self) -> float:
        return wall_side_sign(self.wall_side)


# --- the three parts of a step ------------------------------------------------------------------


class TrackingLaw:
    """The curvature law with its integral state (the module docstring has the equations)."""

    def __init__(self, config: TrackingLawConfig, max_curvature_per_m: float) -> None:
        self.config = check_instance(config, "config", TrackingLawConfig)
        self.max_curvature_per_m = check_positive(max_curvature_per_m, "max_curvature_per_m")
        self.reset()

    def reset(self) -> None:
        self.integral_m2 = 0.0

    def predict(self, e_m: float, psi_rad: float, wz_radps: float, vx_mps: float) -> tuple[float, float]:
        """``(e, psi)`` extrapolated over ``latency_s`` with the last command's yaw rate and the new speed."""
        tau = self.config.latency_s
        psi_p = psi_rad + wz_radps * tau
        e_p = e_m + vx_mps * math.sin(psi_rad + 0.5 * wz_radps * tau) * tau
        return e_p, psi_p

    def bandwidth_scale(self, vx_mps: float) -> float:
        """Factor on both gains that keeps ``v * k_psi`` at most ``max_bandwidth_radps`` (1 below it)."""
        c = self.config
        return min(1.0, c.max_bandwidth_radps / max(vx_mps * c.k_psi_per_m, 1e-9))

    def curvature(self, e_m: float, psi_rad: float, gain: float = 1.0) -> tuple[float, bool]:
        """The law's curvature (1/m) for an offset and yaw, and whether it saturated (no integral term).

        ``gain`` multiplies both ``k_e`` and ``k_psi`` (the recovery after a gap, the bandwidth scale): the same
        damping at ``gain`` times the spatial bandwidth.
        """
        c = self.config
        approach = math.radians(c.max_approach_deg)
        psi_ref = -max(-approach, min(approach, math.atan(gain * c.k_e_per_m * e_m)))
        kappa = gain * c.k_psi_per_m * (math.sin(psi_ref) - math.sin(psi_rad)) - c.k_i_per_m2 * self.integral_m2
        k_max = self.max_curvature_per_m
        return max(-k_max, min(k_max, kappa)), abs(kappa) > k_max

    def integrate(self, e_m: float, vx_mps: float, dt_s: float, saturated: bool) -> None:
        """Add ``e ds`` (``ds = vx dt``, the last command) unless saturated or ``|e|`` is outside the band."""
        c = self.config
        if not saturated and c.k_i_per_m2 > 0 and dt_s > 0 and abs(e_m) < c.integral_band_m:
            lim = c.integral_limit_m2
            self.integral_m2 = max(-lim, min(lim, self.integral_m2 + e_m * vx_mps * dt_s))


class ReacquisitionGate:
    """After a blind stretch, planes are the face only once they agree with dead reckoning over ``probation_m``."""

    def __init__(self, config: ReacquireConfig, d_des_m: float, side_sign: float) -> None:
        self.config = check_instance(config, "config", ReacquireConfig)
        self.d_des_m = d_des_m
        self.side_sign = side_sign
        self.reset()

    def reset(self) -> None:
        self.probation_m: float | None = None  # travel over which planes agreed (None: not re-acquiring)
        self.anchor: tuple[float, float] | None = None  # first agreeing plane of a re-acquisition (e, psi)
        self.blind_at_start_m = 0.0  # blind distance when the re-acquisition started

    @property
    def active(self) -> bool:
        return self.probation_m is not None

    def carry_odometry(self, forward_m: float, left_m: float, dyaw_rad: float) -> None:
        """Move the anchor with the robot's measured motion."""
        if self.anchor is not None:
            ae, apsi = self.anchor
            self.anchor = (ae + lateral_step(forward_m, left_m, apsi + 0.5 * dyaw_rad), apsi + dyaw_rad)

    def carry_command(self, vx_mps: float, wz_radps: float, dt_s: float) -> None:
        """Move the anchor with the last command over ``dt_s``."""
        if self.anchor is not None:
            ae, apsi = self.anchor
            self.anchor = (ae + vx_mps * math.sin(apsi + 0.5 * wz_radps * dt_s) * dt_s, apsi + wz_radps * dt_s)

    def disagrees(self, distance_m: float, heading_deg: float, e_m: float, psi_rad: float, blind_m: float) -> str:
        """Why a plane is not the face lost at the dead-reckoned ``(e_m, psi_rad)`` ("" if it agrees)."""
        c = self.config
        blind = max(blind_m, self.blind_at_start_m)
        e = self.side_sign * (distance_m - self.d_des_m)
        psi_deg = heading_deg
        window = c.window_m + c.growth * blind
        de, dpsi = e - e_m, psi_deg - math.degrees(psi_rad)
        if abs(de) > window or abs(dpsi) > c.window_deg:
            return (f"plane at {distance_m:.3f} m, {heading_deg:+.1f} deg disagrees with dead reckoning "
                    f"({de:+.3f} m, {dpsi:+.1f} deg) after {blind:.2f} m blind: ignored")
        if self.anchor is not None:
            ae, apsi = self.anchor
            de, dpsi = e - ae, psi_deg - math.degrees(apsi)
            if abs(de) > c.consistency_m or abs(dpsi) > c.consistency_deg:
                return (f"plane at {distance_m:.3f} m, {heading_deg:+.1f} deg disagrees with the re-acquired "
                        f"face ({de:+.3f} m, {dpsi:+.1f} deg): re-acquisition restarts")
        return ""

    def screen(self, cand: Candidate, raw: tuple[float, float] | None, e_m: float, psi_rad: float,
               blind_m: float, ds_m: float) -> tuple[Candidate | None, str, bool]:
        """``(candidate or None, why it was held back or "", whether it agreed)`` for one frame.

        ``raw``: the raw plane's ``(distance_m, heading_deg)`` when usable; ``ds_m``: the travel since the last
        frame.  A plane that agrees is evidence of the face (the caller restarts its blind limit); the candidate
        passes once the planes agreed over ``probation_m``.  A parallel face closer than dead reckoning passes at
        once: the robot may be heading into it (planes inside a gap, trunks and the far canopy, lie beyond the face).
        """
        c = self.config
        why = self.disagrees(cand[1], cand[2], e_m, psi_rad, blind_m)
        if not why and raw is not None:
            why = self.disagrees(raw[0], raw[1], e_m, psi_rad, blind_m)
        d_dr = self.d_des_m + self.side_sign * e_m
        closer = (raw is not None and cand[1] < d_dr - c.consistency_m and raw[0] < d_dr - c.consistency_m
                  and abs(cand[2]) <= c.window_deg and abs(raw[1]) <= c.window_deg)
        if closer:
            why = ""
            self.probation_m = c.probation_m
        if why:
            self.probation_m = 0.0
            self.anchor = None
            return None, why, False
        if self.anchor is None and not closer:
            self.anchor = (self.side_sign * (cand[1] - self.d_des_m), math.radians(cand[2]))
            self.blind_at_start_m = max(self.blind_at_start_m, blind_m)
        self.probation_m = (self.probation_m or 0.0) + (0.0 if closer else ds_m)
        if self.probation_m < c.probation_m:
            return None, f"re-acquiring the face: {self.probation_m:.2f} of {c.probation_m:g} m agree", True
        return cand, "", True


class GapRecovery:
    """Raised gains after a gap (``recover_*``) and the outward search when blind for longer than one."""

    def __init__(self, config: GapConfig) -> None:
        self.config = check_instance(config, "config", GapConfig)
        self.reset()

    def reset(self) -> None:
        self.remaining_m: float | None = None  # distance left with raised gains (None: no recovery)
        self.search_m = 0.0  # how far the dead-reckoned line has been moved away from the face

    def measured(self, have_state: bool, blind_before_m: float, ds_m: float) -> None:
        """A measurement is taken after ``blind_before_m`` blind: start the recovery or count it down."""
        c = self.config
        if have_state and blind_before_m >= c.recover_after_m and c.recover_gain > 1:
            self.remaining_m = c.recover_max_m
        elif self.remaining_m is not None:
            self.remaining_m -= ds_m
        self.search_m = 0.0

    def settle(self, e_m: float) -> None:
        """End the recovery once its distance is used up or the offset is inside the band."""
        if self.remaining_m is not None and (self.remaining_m <= 0 or abs(e_m) < self.config.recover_band_m[0]):
            self.remaining_m = None

    def gain(self, e_m: float) -> float:
        """Gain factor of the recovery for an offset: 1 below the band (or no recovery), recover_gain above it."""
        c = self.config
        if self.remaining_m is None:
            return 1.0
        lo, hi = c.recover_band_m
        w = min(1.0, max(0.0, (abs(e_m) - lo) / (hi - lo)))
        return 1.0 + (c.recover_gain - 1.0) * w

    def search(self, blind_m: float) -> float:
        """The outward shift of the target line after ``blind_m`` without a measurement (0 within a gap's length)."""
        c = self.config
        if c.search_after_m is not None:
            over = blind_m - c.search_after_m
            self.search_m = min(c.search_max_m, c.search_rate * over) if over > 0 else 0.0
        return self.search_m


# --- the controller -----------------------------------------------------------------------------


class TrackingController:
    """``step(ControlInputs) -> ControlOutput`` with ``VelocityCommand(vx, 0, wz)`` (a ``RowController``)."""

    entering = False  # no row sides to enter: planes must always cover the view

    def __init__(self, config: TrackingConfig = TrackingConfig()) -> None:
        self.config = check_instance(config, "config", TrackingConfig)
        self.law = TrackingLaw(config.law, config.max_curvature_per_m)
        self.gate = ReacquisitionGate(config.reacquire, config.d_des_m, config.side_sign)
        self.recovery = GapRecovery(config.gaps)
        self.reset()

    @property
    def safety(self) -> SafetyConfig:
        return self.config.safety

    def reset(self) -> None:
        """Forget the row: integral, dead-reckoned state and watchdog."""
        self._watch = Watchdog(self.config.safety)
        self.e_m = 0.0  # lateral offset from the desired line, + = robot's left
        self.psi_rad = 0.0  # yaw relative to the wall, counter-clockwise
        self.law.reset()
        self.gate.reset()
        self.recovery.reset()
        self._cmd = STOP_COMMAND
        self._have_state = False
        self._yaw_int_rad = 0.0  # integral of the commanded yaw rate
        self._wall_dir_rad: float | None = None  # averaged wall direction in that frame (yaw - psi)
        self._was_measured = False
        self._odom: Pose2D | None = None
        self._row_dir_rad: float | None = None  # known row direction in the odometry frame (set_row_direction)

    def set_row_direction(self, yaw_rad: float | None) -> None:
        """The row's direction in the odometry frame (from a map), or None; kept until :meth:`reset`.

        Dead reckoning into a gap then follows it instead of the face's remembered direction, when the two agree
        within ``map_heading_gate_deg`` and the controller gets odometry poses.  In the block_gaps worlds
        (straight rows whose faces bend on wavelengths of 4 m and more) that predicts the face 3 m beyond a gap
        with 4.3 cm RMS instead of 6.0 cm (docs/control.md, "Gaps").
        """
        if yaw_rad is not None and not (isinstance(yaw_rad, (int, float)) and math.isfinite(yaw_rad)):
            raise InputError(f"row direction must be a finite angle in radians or None, got {yaw_rad!r}")
        self._row_dir_rad = None if yaw_rad is None else float(yaw_rad)

    def _gap_wall_direction(self) -> float:
        """The wall direction (odometry frame) to dead-reckon along in a gap: the map's if it agrees, else memory."""
        assert self._wall_dir_rad is not None
        mem = self._wall_dir_rad
        if self._row_dir_rad is None or self._odom is None:
            return mem
        diff = math.remainder(self._row_dir_rad - mem, math.tau)
        return mem + diff if abs(math.degrees(diff)) <= self.config.gaps.map_heading_gate_deg else mem

    def _propagate(self, dt: float, odom: Pose2D | None = None) -> None:
        """Dead-reckon e and psi over dt (straight wall): from odometry if given, else the last command."""
        if odom is not None:
            prev, self._odom = self._odom, odom
            if prev is None:
                self._yaw_int_rad = odom.yaw_rad
                return
            forward, left, dyaw = pose_delta(prev, odom)  # left: the chassis' sideways slide (2wd turns)
            self._yaw_int_rad += dyaw
            if self._have_state:
                self.e_m += lateral_step(forward, left, self.psi_rad + 0.5 * dyaw)
                self.psi_rad += dyaw
            self.gate.carry_odometry(forward, left, dyaw)
            return
        if dt <= 0:
            return
        vx, wz = self._cmd.vx_mps, self._cmd.wz_radps
        self._yaw_int_rad += wz * dt
        if not self._have_state:
            return
        psi_mid = self.psi_rad + 0.5 * wz * dt
        self.e_m += vx * math.sin(psi_mid) * dt
        self.psi_rad += wz * dt
        self.gate.carry_command(vx, wz, dt)

    def _set_from(self, distance_m: float, heading_deg: float) -> None:
        c = self.config
        self.e_m = c.side_sign * (distance_m - c.d_des_m)
        self.psi_rad = math.radians(heading_deg)
        self._have_state = True

    def _remember_heading(self, ds_m: float) -> None:
        mem = self.config.gaps.heading_memory_m
        wall_dir = self._yaw_int_rad - self.psi_rad
        if mem <= 0 or self._wall_dir_rad is None:
            self._wall_dir_rad = wall_dir
            return
        self._wall_dir_rad += min(1.0, ds_m / mem) * (wall_dir - self._wall_dir_rad)

    def _screen(self, inputs: ControlInputs) -> tuple[ControlOutput | None, Candidate | None, str, bool]:
        """``(stop or None, candidate, why a measurement was ignored, raw wall usable)``: the safety checks."""
        c = self.config
        blocked, cause = obstacle_danger(inputs.obstacle_ahead_m, c.safety)
        if cause is not None:
            return self._stop(blocked, cause), None, "", False
        absurd = ""
        raw_ok = False
        if inputs.wall is not None:
            reason, stop = self._watch.screen(inputs.wall)
            if stop:
                return self._stop(reason, StopCause.TOO_CLOSE), None, "", False
            absurd = reason
            raw_ok = not reason
        # candidate measurement: the filtered estimate, else the raw wall
        cand: Candidate | None = None
        estimate = inputs.estimate
        if estimate is not None and estimate.measured and not absurd:
            reason, stop = distance_heading_danger(estimate.distance_m, estimate.heading_deg, c.safety)
            if stop:
                return self._stop(f"filtered {reason}", StopCause.TOO_CLOSE), None, "", False
            if reason:
                absurd = f"filtered {reason}"
            else:
                cov = estimate.covariance
                sig = math.sqrt(max(float(cov[3, 3]), 0.0)) if cov.shape == (4, 4) else 0.0
                cand = ("filtered", estimate.distance_m, estimate.heading_deg, sig)
        return None, cand, absurd, raw_ok

    def _take(self, cand: Candidate | None, blind_at_start_m: float, ds_m: float) -> tuple[str, float]:
        """Follow an accepted measurement, or start dead reckoning into a blind stretch: ``(source, sigma_m)``."""
        source, sigma = "", 0.0
        if cand is not None:
            blind_before = max(blind_at_start_m, self.gate.blind_at_start_m)
            self.recovery.measured(self._have_state, blind_before, ds_m)
            self.gate.reset()
            source, d_m, h_deg, sigma = cand
            self._set_from(d_m, h_deg)
            self._remember_heading(ds_m)
            self.recovery.settle(self.e_m)
        elif self._was_measured and self._have_state and self._wall_dir_rad is not None:
            # entering a blind stretch: dead-reckon from the averaged heading, not the last local one
            self.psi_rad = self._yaw_int_rad - self._gap_wall_direction()
        self._was_measured = bool(source)
        return source, sigma

    def step(self, inputs: ControlInputs) -> ControlOutput:
        """One control step (``inputs.pose``, optional: dead reckoning through gaps uses the measured motion).

        A measured ``estimate`` (or, without one, the raw ``wall``) resets
        the state; otherwise the controller dead-reckons and slows.  A raw
        wall that is too close, or an obstacle closer than ``front_stop_distance_m``
        ahead (``obstacle_ahead_m``, from a forward sensor), stops it; an absurd one is
        ignored.
        """
        c = self.config
        watch = self._watch
        stamp = float(inputs.stamp_s)
        dt = watch.tick(stamp)
        odom, wall = inputs.pose, inputs.wall
        if odom is not None and not isinstance(odom, Pose2D):
            raise InputError(f"odom must be a Pose2D or None, got {type(odom).__name__}")
        self._propagate(dt, odom)
        blind_at_start = watch.blind_distance_m
        stop, cand, absurd, raw_ok = self._screen(inputs)
        if stop is not None:
            return stop
        raw = (wall.distance_m, wall.heading_deg) if wall is not None and raw_ok else None
        after_m = c.reacquire.after_m
        reacquiring = (after_m is not None and watch.blind_distance_m >= after_m and self._have_state) \
            or self.gate.active
        if cand is None and raw is not None and (inputs.estimate is None or reacquiring):
            # no filter, or the filter still rejects a face that the raw plane shows
            cand = ("raw", raw[0], raw[1], 0.0)
        if cand is not None and reacquiring:
            cand, why, agreed = self.gate.screen(cand, raw, self.e_m, self.psi_rad, watch.blind_distance_m,
                                                 abs(self._cmd.vx_mps) * dt)
            absurd = why or absurd
            if agreed:
                watch.measured(stamp)  # a plane that agrees with dead reckoning is evidence of the face
        source, sigma = self._take(cand, blind_at_start, abs(self._cmd.vx_mps) * max(dt, 0.0))
        factor = 1.0
        notes: list[str] = []
        if source:
            watch.measured(stamp)
            decision = Decision.TRACK
        else:
            reason, cause = watch.blind_reason(stamp)
            if absurd:
                reason = f"{absurd}; {reason}"
            if cause is not None or not self._have_state:
                return self._stop(reason, cause or StopCause.NO_MEASUREMENT_YET)
            decision = Decision.SLOW
            factor = c.safety.blind_speed_factor
            notes.append(reason)
            # blind for longer than a gap: perhaps too close to the face for the camera; move away from it
            # (planes agreeing with dead reckoning during a re-acquisition restart the blind distance: back)
            if self.recovery.search(watch.blind_distance_m) > 0:
                notes.append(f"blind longer than a gap: searching {self.recovery.search_m:.2f} m away from the face")
        return self._steer(source, sigma, decision, factor, notes, dt)

    def _steer(self, source: str, sigma: float, decision: Decision, factor: float, notes: list[str],
               dt: float) -> ControlOutput:
        """Slow down for a large error or an uncertain estimate, then the law's command."""
        c = self.config
        err = abs(self.e_m)
        if err > c.slow_error_m:
            factor = min(factor, max(c.min_speed_factor, c.slow_error_m / err))
            notes.append(f"large lateral error {self.e_m:+.3f} m: slowing")
        if c.slow_sigma_m is not None and sigma > c.slow_sigma_m:
            factor = min(factor, max(c.min_speed_factor, c.slow_sigma_m / sigma))
            notes.append(f"uncertain estimate (sigma {sigma:.3f} m): slowing")
        if factor < 1.0 and decision is Decision.TRACK:
            decision = Decision.SLOW
        vx = c.speed_mps * factor
        # extrapolate over the latency with the last command, then the law on the offset from the (searched) line
        e_p, psi_p = self.law.predict(self.e_m, self.psi_rad, self._cmd.wz_radps, vx)
        e_law = e_p - c.side_sign * self.recovery.search_m
        gain = self.recovery.gain(e_law) if source else 1.0
        kappa, saturated = self.law.curvature(e_law, psi_p, gain * self.law.bandwidth_scale(vx))
        if gain > 1.0:
            notes.append(f"recovering after a gap: gains x{gain:.2f}")
        if source:
            self.law.integrate(self.e_m, self._cmd.vx_mps, dt, saturated)
        cmd = VelocityCommand(vx_mps=vx, vy_mps=0.0, wz_radps=vx * kappa)
        head = f"{source or 'dead-reckoned'} e = {self.e_m:+.3f} m, psi = {math.degrees(self.psi_rad):+.2f} deg"
        reason = "; ".join([head + f", kappa = {kappa:+.3f} /m", *notes])
        return self._out(cmd, decision, reason)

    def _stop(self, reason: str, cause: StopCause) -> ControlOutput:
        return self._out(STOP_COMMAND, Decision.STOP, reason, cause)

    def _out(self, cmd: VelocityCommand, decision: Decision, reason: str,
             cause: StopCause | None = None) -> ControlOutput:
        self._cmd = cmd
        self._watch.commanded(cmd.vx_mps)
        return ControlOutput(cmd, decision, reason, cause)
