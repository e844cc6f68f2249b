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
defaults (``k_psi = 2.0 /m``, ``k_e = 0.6 /m``, ``k_i = 0.1 /m²``) give a
natural spatial frequency of about 1.1 /m and damping 0.9 (Routh:
``k_psi² k_e > k_i``).  The measurement is extrapolated over ``latency_s``
with the last command (the vehicle layer's 0.1 s tick and the camera); the
integral runs only while ``|e| < integral_band_m`` and the curvature is not
saturated (no windup while entering a row), and
between measurements (gaps of missing vines) the controller dead-reckons
``e`` and ``psi`` from odometry (or its own commands), at reduced speed,
along the face's remembered direction or a known row direction
(:meth:`TrackingController.set_row_direction`), until the safety limits stop
it.  After a gap both gains are raised (``recover_gain``) while the offset is
large; blind for longer than a gap, it moves away from the face
(``search_after_m``): the side camera cannot see a face that is too close.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from vinerow.control.output import ControlOutput
from vinerow.control.safety import SafetyConfig, Watchdog, distance_heading_danger, obstacle_danger
from vinerow.errors import ConfigError, InputError
from vinerow.geometry import lateral_step, pose_delta
from vinerow.records import (
    STOP_COMMAND,
    WALL_SIDES,
    Decision,
    Pose2D,
    RowEstimate,
    VelocityCommand,
    WallMeasurement,
    wall_side_sign,
)

STEERING_MODES = ("2wd", "4wd")


def max_curvature_per_m(mode: str, wheelbase_m: float, track_m: float, steering_angle_deg: float) -> float:
    """Largest path curvature of base_link (the wheel centre) at full steering lock.

    The vehicle layer (``vehicle.kinematics``) steers the *inner* front wheel
    to ``delta`` and puts the turn centre ``T/2 + L_eff / tan(delta)`` from the
    centre line, with ``L_eff = L`` in 2wd and ``L/2`` in 4wd: 1/1.589 m in 2wd
    and 1/0.940 m in 4wd for the thesis robot.  (The bicycle model
    ``tan(delta) / L`` ignores the track and overestimates it by 22 %.)
    """
    base = wheelbase_m if mode == "2wd" else wheelbase_m / 2.0
    return 1.0 / (track_m / 2.0 + base / math.tan(math.radians(steering_angle_deg)))


@dataclass(frozen=True)
class TrackingConfig:
    """Gains and limits of :class:`TrackingController` (vinerow design, not in the thesis)."""

    d_des_m: float = 0.6  # thesis B.4 line 14: desired distance to the wall
    speed_mps: float = 0.5  # forward speed (issue 5: targets at 0.5 and 1.0 m/s)
    wall_side: str = "right"  # the default camera mount looks right (config.CameraMount)
    mode: str = "2wd"  # front-wheel steering; "4wd" steers the rear wheels in counter-phase
    wheelbase_m: float = 0.75  # config.RobotGeometry.wheelbase_m (B.6)
    track_m: float = 0.58  # config.RobotGeometry.track_m (B.6)
    steering_angle_deg: float = 30.0  # config.RobotGeometry.steering_angle_deg (B.6)
    k_psi_per_m: float = 4.0  # heading gain on curvature (1/m); 2.0 before the distance at the camera height
    k_e_per_m: float = 1.5  # lateral error -> reference heading (1/m); 0.6 before
    # the gains are spatial, so the loop's bandwidth in time is v * k_psi; above max_bandwidth_radps both gains are
    # scaled down together (same damping) so that the vehicle's ~0.15 s of delay and steering rate keep it stable:
    # 4 /m and 1.5 /m at 0.5 m/s, 3 /m and 1.125 /m at 1.0 m/s
    max_bandwidth_radps: float = 3.0
    k_i_per_m2: float = 0.1  # integral of the lateral error over distance (1/m²); 0 disables
    integral_limit_m2: float = 0.5  # |∫e ds| clamp (anti-windup)
    integral_band_m: float = 0.05  # integrate only while |e| is below this (no windup on entry transients)
    max_approach_deg: float = 25.0  # largest reference heading towards the line
    latency_s: float = 0.1  # measurement-to-wheels delay to extrapolate over
    slow_error_m: float = 0.10  # lateral error beyond which the speed falls (halved at twice this)
    slow_sigma_m: float | None = 0.05  # distance std of the estimate beyond which the speed falls; None: ignore
    min_speed_factor: float = 0.3  # the speed never falls below this fraction while tracking
    # re-acquisition after a gap: after reacquire_after_m without a measurement, a plane must agree with the
    # dead-reckoned state (through a gap the camera sees gap edges, trunks and posts that are not the face)
    reacquire_after_m: float = 0.1
    reacquire_probation_m: float = 0.3  # planes must agree over this much travel before the state follows them
    reacquire_window_m: float = 0.10  # |e_measured - e_dead_reckoned| allowed, plus reacquire_growth per blind metre
    reacquire_growth: float = 0.08  # per blind metre (0.03 before the coverage check: see docs "Gaps")
    reacquire_window_deg: float = 10.0
    # ... and with the first agreeing plane of the re-acquisition (carried along by dead reckoning)
    reacquire_consistency_m: float = 0.05
    reacquire_consistency_deg: float = 6.0
    # heading memory for gaps: the wall's direction in the controller's own (commanded) yaw frame, averaged over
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
    recover_gain: float = 1.0  # 1: off (since k_psi 4 and k_e 1.5 are the default, the old 2 x (2.0, 0.6))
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
    safety: SafetyConfig = field(default_factory=SafetyConfig)

    def __post_init__(self) -> None:
        for name in ("d_des_m", "speed_mps", "wheelbase_m", "track_m", "k_psi_per_m", "k_e_per_m",
                     "max_bandwidth_radps", "integral_limit_m2",
                     "integral_band_m", "max_approach_deg", "slow_error_m", "min_speed_factor",
                     "reacquire_after_m", "reacquire_window_m", "reacquire_window_deg",
                     "reacquire_probation_m", "reacquire_consistency_m", "reacquire_consistency_deg"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"TrackingConfig.{name} must be a positive finite number, got {v!r}")
        for name in ("k_i_per_m2", "latency_s", "reacquire_growth", "heading_memory_m", "map_heading_gate_deg",
                     "recover_after_m", "recover_max_m", "search_rate", "search_max_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"TrackingConfig.{name} must be a finite number >= 0, got {v!r}")
        if not (isinstance(self.recover_gain, (int, float)) and math.isfinite(self.recover_gain)
                and self.recover_gain >= 1):
            raise ConfigError(f"TrackingConfig.recover_gain must be a finite number >= 1, got {self.recover_gain!r}")
        band = self.recover_band_m
        if not (isinstance(band, tuple) and len(band) == 2 and all(isinstance(v, (int, float)) for v in band)
                and math.isfinite(band[0]) and math.isfinite(band[1]) and 0 <= band[0] < band[1]):
            raise ConfigError(f"TrackingConfig.recover_band_m must be (low, high) with 0 <= low < high, got {band!r}")
        if self.search_after_m is not None and not (isinstance(self.search_after_m, (int, float))
                                                    and math.isfinite(self.search_after_m) and self.search_after_m > 0):
            raise ConfigError(f"TrackingConfig.search_after_m must be positive or None, got {self.search_after_m!r}")
        if self.slow_sigma_m is not None and not (math.isfinite(self.slow_sigma_m) and self.slow_sigma_m > 0):
            raise ConfigError(f"TrackingConfig.slow_sigma_m must be positive or None, got {self.slow_sigma_m!r}")
        if not 0 < self.steering_angle_deg < 90:
            raise ConfigError(f"TrackingConfig.steering_angle_deg must be in (0, 90), got {self.steering_angle_deg!r}")
        if self.min_speed_factor > 1:
            raise ConfigError("TrackingConfig.min_speed_factor must be at most 1")
        if self.max_approach_deg >= 90:
            raise ConfigError("TrackingConfig.max_approach_deg must be below 90")
        if self.wall_side not in WALL_SIDES:
            raise ConfigError(f"TrackingConfig.wall_side must be one of {WALL_SIDES}, got {self.wall_side!r}")
        if self.mode not in STEERING_MODES:
            raise ConfigError(f"TrackingConfig.mode must be one of {STEERING_MODES}, got {self.mode!r}")
        if not isinstance(self.safety, SafetyConfig):
            raise ConfigError("TrackingConfig.safety must be a SafetyConfig")

    @property
    def max_curvature_per_m(self) -> float:
        """:func:`max_curvature_per_m` of this mode and geometry (0.629 /m in 2wd, 1.064 /m in 4wd)."""
        return max_curvature_per_m(self.mode, self.wheelbase_m, self.track_m, self.steering_angle_deg)

    @property
    def side_sign(self) -> float:
        return wall_side_sign(self.wall_side)


class TrackingController:
    """``step(estimate, wall, stamp_s) -> ControlOutput`` with ``VelocityCommand(vx, 0, wz)``."""

    def __init__(self, config: TrackingConfig = TrackingConfig()) -> None:
        if not isinstance(config, TrackingConfig):
            raise ConfigError(f"config must be a TrackingConfig, got {type(config).__name__}")
        self.config = config
        self.reset()

    def reset(self) -> None:
        """Forget the row: integral, dead-reckoned state and watchdog."""
        self._watch = Watchdog(self.config.safety)
        self.e_m = 0.0  # lateral offset from the desired line, + = robot's left
        self.psi_rad = 0.0  # yaw relative to the wall, counter-clockwise
        self.integral_m2 = 0.0
        self._cmd = STOP_COMMAND
        self._have_state = False
        self._probation_m: float | None = None
        self._yaw_int_rad = 0.0  # integral of the commanded yaw rate
        self._wall_dir_rad: float | None = None  # averaged wall direction in that frame (yaw - psi)
        self._was_measured = False
        self._odom: Pose2D | None = None
        self._anchor: tuple[float, float] | None = None  # first agreeing plane of a re-acquisition (e, psi)
        self._blind_at_reacquire_m = 0.0  # blind distance when the re-acquisition started
        self._row_dir_rad: float | None = None  # known row direction in the odometry frame (set_row_direction)
        self._recover_m: float | None = None  # recovery after a gap: distance left with raised gains
        self.search_m = 0.0  # how far the dead-reckoned line has been moved away from the face (search outward)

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
        return mem + diff if abs(math.degrees(diff)) <= self.config.map_heading_gate_deg else mem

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
            if self._anchor is not None:
                ae, apsi = self._anchor
                self._anchor = (ae + lateral_step(forward, left, apsi + 0.5 * dyaw), apsi + dyaw)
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
        if self._anchor is not None:
            ae, apsi = self._anchor
            self._anchor = (ae + vx * math.sin(apsi + 0.5 * wz * dt) * dt, apsi + wz * dt)

    def _disagrees(self, distance_m: float, heading_deg: float, force: bool = False) -> str:
        """Why a measurement after a blind stretch is not the face we lost ("" if it agrees)."""
        c = self.config
        blind = max(self._watch.blind_distance_m, self._blind_at_reacquire_m)
        if not self._have_state or (blind < c.reacquire_after_m and not force):
            return ""
        e = c.side_sign * (distance_m - c.d_des_m)
        psi_deg = heading_deg
        window = c.reacquire_window_m + c.reacquire_growth * blind
        de, dpsi = e - self.e_m, psi_deg - math.degrees(self.psi_rad)
        if abs(de) > window or abs(dpsi) > c.reacquire_window_deg:
            return (f"plane at {distance_m:.3f} m, {heading_deg:+.1f} deg disagrees with dead reckoning "
                    f"({de:+.3f} m, {dpsi:+.1f} deg) after {blind:.2f} m blind: ignored")
        if self._anchor is not None:
            # and with the first agreeing plane of this re-acquisition, carried along by dead reckoning
            ae, apsi = self._anchor
            de, dpsi = e - ae, psi_deg - math.degrees(apsi)
            if abs(de) > c.reacquire_consistency_m or abs(dpsi) > c.reacquire_consistency_deg:
                return (f"plane at {distance_m:.3f} m, {heading_deg:+.1f} deg disagrees with the re-acquired "
                        f"face ({de:+.3f} m, {dpsi:+.1f} deg): re-acquisition restarts")
        return ""

    def _set_from(self, distance_m: float, heading_deg: float) -> None:
        c = self.config
        self.e_m = c.side_sign * (distance_m - c.d_des_m)
        self.psi_rad = math.radians(heading_deg)
        self._have_state = True

    def _remember_heading(self, ds_m: float) -> None:
        mem = self.config.heading_memory_m
        wall_dir = self._yaw_int_rad - self.psi_rad
        if mem <= 0 or self._wall_dir_rad is None:
            self._wall_dir_rad = wall_dir
            return
        self._wall_dir_rad += min(1.0, ds_m / mem) * (wall_dir - self._wall_dir_rad)

    def recovery_gain(self, e_m: float) -> float:
        """Gain factor of the recovery after a gap for an offset: 1 below the band, recover_gain above it."""
        c = self.config
        if self._recover_m is None:
            return 1.0
        lo, hi = c.recover_band_m
        w = min(1.0, max(0.0, (abs(e_m) - lo) / (hi - lo)))
        return 1.0 + (c.recover_gain - 1.0) * w

    def curvature(self, e_m: float, psi_rad: float, gain: float = 1.0) -> tuple[float, bool]:
        """The law's curvature (1/m) for an offset and yaw, and whether it saturated (no integral term).

        ``gain`` multiplies both ``k_e`` and ``k_psi`` (the recovery after a gap): the same damping at ``gain``
        times the spatial bandwidth.
        """
        c = self.config
        approach = math.radians(c.max_approach_deg)
        psi_ref = -max(-approach, min(approach, math.atan(gain * c.k_e_per_m * e_m)))
        kappa = gain * c.k_psi_per_m * (math.sin(psi_ref) - math.sin(psi_rad)) - c.k_i_per_m2 * self.integral_m2
        k_max = c.max_curvature_per_m
        return max(-k_max, min(k_max, kappa)), abs(kappa) > k_max

    def step(
        self,
        estimate: RowEstimate | None,
        wall: WallMeasurement | None,
        stamp_s: float,
        obstacle_ahead_m: float | None = None,
        odom: Pose2D | None = None,
    ) -> ControlOutput:
        """One control step.

        ``odom`` (optional, base_link in the odometry frame): dead reckoning
        through gaps then uses the measured motion instead of the commands.

        A measured ``estimate`` (or, without one, the raw ``wall``) resets
        the state; otherwise the controller dead-reckons and slows.  A raw
        wall that is too close, or an obstacle closer than ``front_stop_distance_m``
        ahead (``obstacle_ahead_m``, from a forward sensor), stops it; an absurd one is
        ignored.
        """
        c = self.config
        watch = self._watch
        stamp = float(stamp_s)
        dt = watch.tick(stamp)
        if odom is not None and not isinstance(odom, Pose2D):
            raise InputError(f"odom must be a Pose2D or None, got {type(odom).__name__}")
        self._propagate(dt, odom)
        blind_at_start = watch.blind_distance_m
        blocked = obstacle_danger(obstacle_ahead_m, c.safety)
        if blocked:
            return self._stop(blocked)
        absurd = ""
        raw_ok = False
        if wall is not None:
            reason, stop = watch.screen(wall)
            if stop:
                return self._stop(reason)
            absurd = reason
            raw_ok = not reason
        # candidate measurement: the filtered estimate, else the raw wall
        cand: tuple[str, float, float, float] | None = None
        if estimate is not None and estimate.measured and not absurd:
            reason, stop = distance_heading_danger(estimate.distance_m, estimate.heading_deg, c.safety)
            if stop:
                return self._stop(f"filtered {reason}")
            if reason:
                absurd = f"filtered {reason}"
            else:
                cov = estimate.covariance
                sig = math.sqrt(max(float(cov[3, 3]), 0.0)) if cov.shape == (4, 4) else 0.0
                cand = ("filtered", estimate.distance_m, estimate.heading_deg, sig)
        blind = watch.blind_distance_m >= c.reacquire_after_m and self._have_state
        reacquiring = blind or self._probation_m is not None
        if cand is None and wall is not None and raw_ok and (estimate is None or reacquiring):
            # no filter, or the filter still rejects a face that the raw plane shows
            cand = ("raw", wall.distance_m, wall.heading_deg, 0.0)
        source = ""
        sigma = 0.0
        if cand is not None and reacquiring:
            # re-acquisition: the raw plane (if any) and the candidate must agree with dead reckoning,
            # over reacquire_probation_m of travel, before the state follows the measurements again
            why = self._disagrees(cand[1], cand[2], force=True)
            if not why and wall is not None and raw_ok:
                why = self._disagrees(wall.distance_m, wall.heading_deg, force=True)
            d_dr = c.d_des_m + c.side_sign * self.e_m
            closer = (wall is not None and raw_ok and cand[1] < d_dr - c.reacquire_consistency_m
                      and wall.distance_m < d_dr - c.reacquire_consistency_m
                      and abs(cand[2]) <= c.reacquire_window_deg and abs(wall.heading_deg) <= c.reacquire_window_deg)
            if closer:
                # a parallel face closer than dead reckoning says: the robot may be heading into it; take it now
                # (planes inside a gap, trunks and the far canopy, lie beyond the face, never closer)
                why = ""
                self._probation_m = c.reacquire_probation_m
            if why:
                self._probation_m = 0.0
                self._anchor = None
                absurd = why
                cand = None
            else:
                if self._anchor is None and not closer:
                    self._anchor = (c.side_sign * (cand[1] - c.d_des_m), math.radians(cand[2]))
                    self._blind_at_reacquire_m = max(self._blind_at_reacquire_m, watch.blind_distance_m)
                self._probation_m = (self._probation_m or 0.0) + (0.0 if closer else abs(self._cmd.vx_mps) * dt)
                # a plane that agrees with dead reckoning is evidence of the face: the blind limit restarts
                watch.measured(stamp)
                if self._probation_m < c.reacquire_probation_m:
                    absurd = f"re-acquiring the face: {self._probation_m:.2f} of {c.reacquire_probation_m:g} m agree"
                    cand = None
        ds_cmd = abs(self._cmd.vx_mps) * max(dt, 0.0)
        if cand is not None:
            blind_before = max(blind_at_start, self._blind_at_reacquire_m)
            if self._have_state and blind_before >= c.recover_after_m and c.recover_gain > 1:
                self._recover_m = c.recover_max_m  # first measurement after a gap: recover with raised gains
            elif self._recover_m is not None:
                self._recover_m -= ds_cmd
            self._probation_m = None
            self._anchor = None
            self._blind_at_reacquire_m = 0.0
            self.search_m = 0.0
            source, d_m, h_deg, sigma = cand
            self._set_from(d_m, h_deg)
            self._remember_heading(ds_cmd)
            if self._recover_m is not None and (self._recover_m <= 0 or abs(self.e_m) < c.recover_band_m[0]):
                self._recover_m = None
        elif self._was_measured and self._have_state and self._wall_dir_rad is not None:
            # entering a blind stretch: dead-reckon from the averaged heading, not the last local one
            self.psi_rad = self._yaw_int_rad - self._gap_wall_direction()
        self._was_measured = bool(source)
        factor = 1.0
        notes: list[str] = []
        if source:
            watch.measured(stamp)
            decision = Decision.TRACK
        else:
            reason, stop = watch.blind_reason(stamp)
            if absurd:
                reason = f"{absurd}; {reason}"
            if stop or not self._have_state:
                return self._stop(reason)
            decision = Decision.SLOW
            factor = c.safety.blind_speed_factor
            notes.append(reason)
            if c.search_after_m is not None:
                # blind for longer than a gap: perhaps too close to the face for the camera; move away from it
                # (planes agreeing with dead reckoning during a re-acquisition restart the blind distance: back)
                over = watch.blind_distance_m - c.search_after_m
                self.search_m = min(c.search_max_m, c.search_rate * over) if over > 0 else 0.0
                if self.search_m > 0:
                    notes.append(f"blind longer than a gap: searching {self.search_m:.2f} m away from the face")
        # slow down for a large error or an uncertain estimate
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
        # extrapolate over the latency with the last command, then the law
        tau = c.latency_s
        psi_p = self.psi_rad + self._cmd.wz_radps * tau
        e_p = self.e_m + vx * math.sin(self.psi_rad + 0.5 * self._cmd.wz_radps * tau) * tau
        # the law works on the offset from the (searched) target line; the recovery gain on that offset
        e_law = e_p - c.side_sign * self.search_m
        gain = self.recovery_gain(e_law) if source else 1.0
        speed_scale = min(1.0, c.max_bandwidth_radps / max(vx * c.k_psi_per_m, 1e-9))
        kappa, saturated = self.curvature(e_law, psi_p, gain * speed_scale)
        if gain > 1.0:
            notes.append(f"recovering after a gap: gains x{gain:.2f}")
        if source and not saturated and c.k_i_per_m2 > 0 and dt > 0 and err < c.integral_band_m:
            lim = c.integral_limit_m2
            self.integral_m2 = max(-lim, min(lim, self.integral_m2 + self.e_m * self._cmd.vx_mps * dt))
        cmd = VelocityCommand(vx_mps=vx, vy_mps=0.0, wz_radps=vx * kappa)
        head = f"{source or 'dead-reckoned'} e = {self.e_m:+.3f} m, psi = {math.degrees(self.psi_rad):+.2f} deg"
        reason = "; ".join([head + f", kappa = {kappa:+.3f} /m", *notes])
        return self._out(cmd, decision, reason)

    def _stop(self, reason: str) -> ControlOutput:
        return self._out(STOP_COMMAND, Decision.STOP, reason)

    def _out(self, cmd: VelocityCommand, decision: Decision, reason: str) -> ControlOutput:
        self._cmd = cmd
        self._watch.commanded(cmd.vx_mps)
        return ControlOutput(cmd, decision, reason)
