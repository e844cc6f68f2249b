"""Headland turns that fit the headland: the fastest manoeuvre of a four-wheel-steer robot whose footprint stays in it.

Not in the thesis (its robot follows one wall); issue 14, "Turns that fit the headland".  A car can only drive a
turn of bounded curvature (today's 2wd Dubins turn, :func:`vinerow.control.rows.dubins_path`); the thesis robot
can also steer both axles in counter-phase (4wd: the ``L / tan 30 deg`` part of the radius halves, 0.94 m instead
of 1.59 m at full lock), spin in place (circ) and crab sideways (side), at the price of stopping for a mode
change (the I/O board's pulses 1 s apart then ``securetime`` 5 s, B.5; 7 s from 2wd to circ).

:func:`choose_turn` plans, from the pose where the row ended to the entry pose of the next side, each of

* ``2wd``: the Dubins path at ``turn_radius_factor`` (1.1) times the 2wd lock radius (1.75 m), no stop;
* ``4wd``: the Dubins path at 1.1 times the 4wd lock radius (1.03 m), a mode change before and after;
* ``spin-crab``: straight on to where the goal is not behind, spin to the goal heading, crab onto the goal line,
  straight on to the goal (3 mode changes: circ, side, 2wd);
* ``spin-drive-spin``: spin to face the goal, drive straight to it, spin to its heading (4 mode changes),

and returns the fastest whose swept footprint stays inside the headland, or raises :class:`ConfigError` naming
what each would need.  Geometry: the row-end line (:class:`Headland`) runs across the rows through the row end,
``out`` points along the rows out of the block, and the headland edge lies ``width_m`` beyond the line.  Every
footprint corner (the rectangle of ``footprint_m``, centred on base_link) must stay ``margin_m`` (0.1 m, for the
path follower's error) behind the edge, and everything but a straight lead-in along the start heading and a
straight lead-out along the goal heading must stay beyond the row-end line (no turning, spinning or crabbing
beside the canopy or the end posts: a spin sweeps a circle of half the footprint's diagonal, 0.60 m, as far
as the followed face is).  A lead-in or lead-out is added where the start or the goal is too close to the
row-end line for that.

Estimated time: every segment's distance over its speed (``speed_mps`` on paths, ``crab_speed_mps`` sideways,
``rotation_speed_radps`` spinning), plus ``speed / (2 accel)`` for each end of a segment where the robot has to
stand still (a mode change, a spin, a crab; the robot is moving at ``speed_mps`` at the start and at the goal),
plus each mode change, ``pulses * pulse_gap_s + securetime_s`` (as ``vinerow.vehicle.modes``).  A segment is
taken to be long enough to reach its speed.

Example (the mission's turn at a row end, 1 m into a 4 m headland, into the same alley 0.9 m across)::

    import math
    from vinerow.control.turns import Headland, choose_turn
    from vinerow.records import Pose2D

    headland = Headland(end_x_m=30.0, end_y_m=0.8, out_rad=0.0, width_m=4.0)
    turn = choose_turn(Pose2D(31.0, 0.8, 0.0), Pose2D(32.0, 1.7, math.pi), headland)
    turn.name, turn.time_s, [s.mode for s in turn.segments]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from vinerow.checks import check_choice, check_finite, check_instance, check_positive
from vinerow.config import RobotGeometry
from vinerow.control.rows import Path, dubins_path
from vinerow.control.tracking import curvature_limit_per_m
from vinerow.errors import ConfigError, InputError
from vinerow.records import FloatArray, Pose2D, SteeringMode

MANOEUVRES = ("2wd", "4wd", "spin-crab", "spin-drive-spin")
_EPS = 1e-9
_PAD_M = 1e-3  # the sampled sweep is this close to the continuous one (steps of step_m and 1 deg)
_SPIN_STEP_RAD = math.radians(1.0)


@dataclass(frozen=True)
class Headland:
    """The open ground beyond a row end: the row-end line through ``(end_x_m, end_y_m)`` across the rows,
    ``out_rad`` the direction along the rows out of the block, and ``width_m`` of headland beyond the line."""

    end_x_m: float
    end_y_m: float
    out_rad: float
    width_m: float

    def __post_init__(self) -> None:
        for name in ("end_x_m", "end_y_m", "out_rad"):
            check_finite(getattr(self, name), f"Headland.{name}")
        check_positive(self.width_m, "Headland.width_m", allow_zero=True)

    @property
    def out(self) -> FloatArray:
        return np.array([math.cos(self.out_rad), math.sin(self.out_rad)])

    def beyond_m(self, points: FloatArray) -> FloatArray:
        """Signed distance of world points (N, 2) beyond the row-end line (negative: among the rows)."""
        p = np.asarray(points, dtype=np.float64)
        return np.asarray((p[:, 0] - self.end_x_m) * math.cos(self.out_rad)
                          + (p[:, 1] - self.end_y_m) * math.sin(self.out_rad))


@dataclass(frozen=True)
class TurnPlannerConfig:
    """Speeds, mode-change times and the robot for :func:`choose_turn` (vinerow design, thesis values)."""

    speed_mps: float = 0.4  # along 2wd / 4wd paths (TurnConfig.speed_mps)
    turn_radius_factor: float = 1.1  # path radius / the lock radius (TurnConfig.turn_radius_factor)
    rotation_speed_radps: float = 0.2  # spinning in circ (B.4 lines 39, 43: rightRot / leftRot angular.z)
    crab_speed_mps: float = 0.2  # crabbing in side (B.4 lines 47, 51: goFurther / goCloser linear.y)
    accel_mps2: float = 0.5  # B.5 AccelRate 0.05 per 10 Hz tick at 1 m/s full scale
    securetime_s: float = 5.0  # B.5 line 28: securetime after a mode change's pulses
    pulse_gap_s: float = 1.0  # B.5: sleep(1) after each robo_io pulse
    margin_m: float = 0.1  # kept between the footprint and the headland edge (path-following error)
    step_m: float = 0.02  # sampling of the paths for the swept footprint
    manoeuvres: tuple[str, ...] = MANOEUVRES  # the candidates, any of MANOEUVRES
    geometry: RobotGeometry = field(default_factory=RobotGeometry)
    # (length, width); None: wheelbase + 2 wheel radii by track + wheel width, as the simulator's collision check
    footprint_m: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for name in ("speed_mps", "rotation_speed_radps", "crab_speed_mps", "accel_mps2", "step_m"):
            check_positive(getattr(self, name), f"TurnPlannerConfig.{name}")
        for name in ("securetime_s", "pulse_gap_s", "margin_m"):
            check_positive(getattr(self, name), f"TurnPlannerConfig.{name}", allow_zero=True)
        if not (math.isfinite(self.turn_radius_factor) and self.turn_radius_factor >= 1.0):
            raise ConfigError(f"TurnPlannerConfig.turn_radius_factor must be >= 1, got {self.turn_radius_factor!r}")
        if not self.manoeuvres:
            raise ConfigError("TurnPlannerConfig.manoeuvres must name at least one manoeuvre")
        for name in self.manoeuvres:
            check_choice(name, "TurnPlannerConfig.manoeuvres", MANOEUVRES)
        check_instance(self.geometry, "TurnPlannerConfig.geometry", RobotGeometry)
        if self.footprint_m is not None:
            for v in self.footprint_m:
                check_positive(v, "TurnPlannerConfig.footprint_m")

    @property
    def footprint(self) -> tuple[float, float]:
        """(length, width) of the robot's footprint: 1.01 x 0.66 m for the thesis robot (as the simulator's)."""
        if self.footprint_m is not None:
            return (float(self.footprint_m[0]), float(self.footprint_m[1]))
        g = self.geometry
        return (g.wheelbase_m + 2 * g.wheel_radius_m, g.track_m + g.wheel_width_m)

    def radius_m(self, mode: SteeringMode) -> float:
        """Path radius in 2wd or 4wd: the factor times the lock radius (1.75 m and 1.03 m for the thesis robot)."""
        return self.turn_radius_factor / curvature_limit_per_m(mode, self.geometry)

    @property
    def spin_radius_m(self) -> float:
        """Radius of the circle a spin sweeps: half the footprint's diagonal (0.60 m)."""
        length, width = self.footprint
        return 0.5 * math.hypot(length, width)

    @property
    def rim_radius_m(self) -> float:
        """Distance of each wheel from the centre (B.6 ``diag``): spin speeds are rim speeds."""
        return 0.5 * math.hypot(self.geometry.track_m, self.geometry.wheelbase_m)


def mode_change_s(source: SteeringMode, target: SteeringMode, config: TurnPlannerConfig = TurnPlannerConfig()) -> float:
    """Time of a mode change: one pulse per I/O output that changes (4wd, side, circ), 1 s apart, then securetime."""
    if source is target:
        return 0.0
    levels = {SteeringMode.TWO_WD: (0, 0, 0), SteeringMode.FOUR_WD: (0, 0, 1), SteeringMode.SIDE: (1, 0, 1),
              SteeringMode.CIRC: (0, 1, 1)}
    pulses = sum(a != b for a, b in zip(levels[source], levels[target], strict=True))
    return pulses * config.pulse_gap_s + config.securetime_s


@dataclass(frozen=True)
class TurnSegment:
    """One piece of a manoeuvre in one steering mode: a path (2wd, 4wd), a spin (circ) or a crab (side)."""

    mode: SteeringMode
    start: Pose2D
    end: Pose2D
    distance_m: float  # path length, crab distance, or the rim distance of a spin (|angle| x rim radius)
    speed_mps: float  # along the path, sideways, or at the rim
    path: Path | None = None  # 2wd / 4wd: points (x, y, yaw, curvature)
    spin_rad: float = 0.0  # circ: rotation in place, counter-clockwise positive
    crab_m: float = 0.0  # side: sideways distance, positive to the left (base_link +y)

    @property
    def kind(self) -> str:
        return "spin" if self.mode is SteeringMode.CIRC else "crab" if self.mode is SteeringMode.SIDE else "path"

    @property
    def time_s(self) -> float:
        """Driving time at speed (the stops and mode changes are in :attr:`Manoeuvre.time_s`)."""
        return self.distance_m / self.speed_mps

    def poses(self, step_m: float = 0.02, step_rad: float = _SPIN_STEP_RAD) -> FloatArray:
        """Sampled poses (N, 3: x, y, yaw) along the segment, both ends included."""
        if self.path is not None:
            return np.asarray(self.path.points[:, :3])
        a = np.array([self.start.x_m, self.start.y_m, self.start.yaw_rad])
        b = np.array([self.end.x_m, self.end.y_m, self.start.yaw_rad + self.spin_rad])
        n = 1 + max(1, math.ceil(abs(self.spin_rad) / step_rad)) if self.spin_rad else 2
        return np.asarray(a + np.linspace(0.0, 1.0, n)[:, None] * (b - a))


@dataclass(frozen=True)
class Manoeuvre:
    """A planned headland turn: its segments, estimated time and how much headland its footprint needs."""

    name: str
    segments: tuple[TurnSegment, ...]
    time_s: float  # driving, stops and mode changes, from the start (moving) to the goal (moving)
    mode_changes: int
    headland_needed_m: float  # farthest footprint corner beyond the row-end line, plus the margin
    behind_row_end_m: float  # how far the turning part (not the lead-in/out) reaches back among the rows; <= 0 ok


def footprint_corners(poses: FloatArray, footprint_m: tuple[float, float]) -> FloatArray:
    """The four corners of the footprint rectangle at each pose (N, 3) -> (4 N, 2), world frame."""
    p = np.asarray(poses, dtype=np.float64)
    hl, hw = 0.5 * footprint_m[0], 0.5 * footprint_m[1]
    c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
    out = [np.column_stack([p[:, 0] + c * dx - s * dy, p[:, 1] + s * dx + c * dy])
           for dx, dy in ((hl, hw), (hl, -hw), (-hl, hw), (-hl, -hw))]
    return np.concatenate(out)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _ahead(pose: Pose2D, d: float) -> Pose2D:
    return Pose2D(pose.x_m + d * math.cos(pose.yaw_rad), pose.y_m + d * math.sin(pose.yaw_rad), pose.yaw_rad)


def _straight(start: Pose2D, length_m: float, mode: SteeringMode, cfg: TurnPlannerConfig) -> TurnSegment:
    n = max(1, math.ceil(length_m / cfg.step_m))
    d = np.linspace(0.0, length_m, n + 1)
    pts = np.column_stack([start.x_m + d * math.cos(start.yaw_rad), start.y_m + d * math.sin(start.yaw_rad),
                           np.full_like(d, start.yaw_rad), np.zeros_like(d)])
    return TurnSegment(mode, start, _ahead(start, length_m), length_m, cfg.speed_mps, Path("S", length_m, pts))


def _spin(at: Pose2D, to_yaw: float, cfg: TurnPlannerConfig) -> TurnSegment:
    angle = _wrap(to_yaw - at.yaw_rad)
    end = Pose2D(at.x_m, at.y_m, at.yaw_rad + angle)
    r = cfg.rim_radius_m
    return TurnSegment(SteeringMode.CIRC, at, end, abs(angle) * r, cfg.rotation_speed_radps * r, spin_rad=angle)


def _crab(at: Pose2D, left_m: float, cfg: TurnPlannerConfig) -> TurnSegment:
    end = Pose2D(at.x_m - left_m * math.sin(at.yaw_rad), at.y_m + left_m * math.cos(at.yaw_rad), at.yaw_rad)
    return TurnSegment(SteeringMode.SIDE, at, end, abs(left_m), cfg.crab_speed_mps, crab_m=left_m)


def _lead(pose: Pose2D, along: float, need_m: float, headland: Headland) -> float:
    """How far to drive along ``along * heading`` from ``pose`` until it is ``need_m`` beyond the row-end line."""
    outward = along * (math.cos(pose.yaw_rad) * math.cos(headland.out_rad)
                       + math.sin(pose.yaw_rad) * math.sin(headland.out_rad))
    short = need_m - float(headland.beyond_m(np.array([[pose.x_m, pose.y_m]]))[0])
    if short <= 0 or outward <= _EPS:
        return 0.0
    return short / outward


def _extent_m(yaw: float, headland: Headland, cfg: TurnPlannerConfig) -> float:
    """Half the footprint's extent along the rows at heading ``yaw``."""
    length, width = cfg.footprint
    rel = yaw - headland.out_rad
    return 0.5 * length * abs(math.cos(rel)) + 0.5 * width * abs(math.sin(rel))


def _dubins(start: Pose2D, goal: Pose2D, headland: Headland, mode: SteeringMode,
            cfg: TurnPlannerConfig) -> tuple[list[TurnSegment], list[TurnSegment], list[TurnSegment]]:
    lead_in = _lead(start, 1.0, _extent_m(start.yaw_rad, headland, cfg), headland)
    lead_out = _lead(goal, -1.0, _extent_m(goal.yaw_rad, headland, cfg), headland)
    a, b = _ahead(start, lead_in), _ahead(goal, -lead_out)
    path = dubins_path(a, b, cfg.radius_m(mode), step_m=cfg.step_m)
    turn = TurnSegment(mode, a, b, path.length_m, cfg.speed_mps, path)
    first = [_straight(start, lead_in, SteeringMode.TWO_WD, cfg)] if lead_in > _EPS else []
    last = [_straight(b, lead_out, SteeringMode.TWO_WD, cfg)] if lead_out > _EPS else []
    return first, [turn], last


def _spin_crab(start: Pose2D, goal: Pose2D, headland: Headland,
               cfg: TurnPlannerConfig) -> tuple[list[TurnSegment], list[TurnSegment], list[TurnSegment]]:
    hs = np.array([math.cos(start.yaw_rad), math.sin(start.yaw_rad)])
    hg = np.array([math.cos(goal.yaw_rad), math.sin(goal.yaw_rad)])
    gs = np.array([goal.x_m - start.x_m, goal.y_m - start.y_m])
    k, c = float(hs @ hg), float(gs @ hg)
    # spin where it is clear of the rows and where the goal is not behind the goal heading after the crab
    lead_in = max(_lead(start, 1.0, cfg.spin_radius_m, headland), c / k if k < -_EPS else 0.0)
    if c - lead_in * k < -1e-6:
        raise InputError("the goal lies behind the start along the goal heading")
    p = _ahead(start, lead_in)
    spin = _spin(p, goal.yaw_rad, cfg)
    left = np.array([-hg[1], hg[0]])
    offset = float((np.array([goal.x_m, goal.y_m]) - np.array([p.x_m, p.y_m])) @ left)
    middle = [spin] + ([_crab(spin.end, offset, cfg)] if abs(offset) > _EPS else [])
    q = middle[-1].end
    rest = max(0.0, float((np.array([goal.x_m - q.x_m, goal.y_m - q.y_m])) @ hg))
    first = [_straight(start, lead_in, SteeringMode.TWO_WD, cfg)] if lead_in > _EPS else []
    last = [_straight(Pose2D(q.x_m, q.y_m, goal.yaw_rad), rest, SteeringMode.TWO_WD, cfg)] if rest > _EPS else []
    return first, middle, last


def _spin_drive_spin(start: Pose2D, goal: Pose2D, headland: Headland,
                     cfg: TurnPlannerConfig) -> tuple[list[TurnSegment], list[TurnSegment], list[TurnSegment]]:
    lead_in = _lead(start, 1.0, cfg.spin_radius_m, headland)
    lead_out = _lead(goal, -1.0, cfg.spin_radius_m, headland)
    p, q = _ahead(start, lead_in), _ahead(goal, -lead_out)
    across = math.hypot(q.x_m - p.x_m, q.y_m - p.y_m)
    if across > _EPS:
        face = _spin(p, math.atan2(q.y_m - p.y_m, q.x_m - p.x_m), cfg)
        drive = _straight(face.end, across, SteeringMode.TWO_WD, cfg)
        middle = [face, drive, _spin(drive.end, goal.yaw_rad, cfg)]
    else:
        middle = [_spin(p, goal.yaw_rad, cfg)]
    first = [_straight(start, lead_in, SteeringMode.TWO_WD, cfg)] if lead_in > _EPS else []
    last = [_straight(q, lead_out, SteeringMode.TWO_WD, cfg)] if lead_out > _EPS else []
    return first, middle, last


def _timing(segments: list[TurnSegment], mode: SteeringMode, cfg: TurnPlannerConfig) -> tuple[float, int]:
    """Estimated time and the number of mode changes (module docstring), from and to moving in ``mode``."""
    modes = [mode] + [s.mode for s in segments] + [mode]
    speeds = [cfg.speed_mps] + [s.speed_mps for s in segments] + [cfg.speed_mps]
    paths = [True] + [s.kind == "path" for s in segments] + [True]
    total = sum(s.time_s for s in segments)
    changes = 0
    for i in range(len(modes) - 1):
        if modes[i] is not modes[i + 1]:
            total += mode_change_s(modes[i], modes[i + 1], cfg)
            changes += 1
        if modes[i] is not modes[i + 1] or not (paths[i] and paths[i + 1]):
            total += (speeds[i] + speeds[i + 1]) / (2.0 * cfg.accel_mps2)
    return total, changes


def plan_turn(name: str, start: Pose2D, goal: Pose2D, headland: Headland, mode: SteeringMode = SteeringMode.TWO_WD,
              config: TurnPlannerConfig = TurnPlannerConfig()) -> Manoeuvre:
    """One manoeuvre of :data:`MANOEUVRES` from ``start`` to ``goal``, whether it fits the headland or not."""
    check_choice(name, "manoeuvre", MANOEUVRES)
    if name in ("2wd", "4wd"):
        first, middle, last = _dubins(start, goal, headland, SteeringMode(name), config)
    elif name == "spin-crab":
        first, middle, last = _spin_crab(start, goal, headland, config)
    else:
        first, middle, last = _spin_drive_spin(start, goal, headland, config)
    # straight pieces are driven in the mode the rows are followed in (no mode change of their own)
    first, middle, last = ([replace(g, mode=mode) if g.path is not None and g.path.word == "S" else g for g in part]
                           for part in (first, middle, last))
    segments = first + middle + last
    step = config.step_m
    every = footprint_corners(np.concatenate([s.poses(step) for s in segments]), config.footprint)
    turning = footprint_corners(np.concatenate([s.poses(step) for s in middle]), config.footprint)
    time_s, changes = _timing(segments, mode, config)
    return Manoeuvre(name, tuple(segments), time_s, changes,
                     float(np.max(headland.beyond_m(every))) + _PAD_M + config.margin_m,
                     -float(np.min(headland.beyond_m(turning))))


def turn_options(start: Pose2D, goal: Pose2D, headland: Headland, mode: SteeringMode = SteeringMode.TWO_WD,
                 config: TurnPlannerConfig = TurnPlannerConfig()) -> list[tuple[str, Manoeuvre | None, str]]:
    """Every candidate of ``config.manoeuvres`` as ``(name, manoeuvre or None, why it does not fit or "")``."""
    for pose, what in ((start, "start"), (goal, "goal")):
        if not all(math.isfinite(v) for v in (pose.x_m, pose.y_m, pose.yaw_rad)):
            raise InputError(f"choose_turn: the {what} pose must be finite, got {pose!r}")
    check_choice(mode, "mode", (SteeringMode.TWO_WD, SteeringMode.FOUR_WD))
    out: list[tuple[str, Manoeuvre | None, str]] = []
    for name in config.manoeuvres:
        try:
            m = plan_turn(name, start, goal, headland, mode, config)
        except InputError as exc:
            out.append((name, None, str(exc)))
            continue
        if m.behind_row_end_m > 1e-6:
            out.append((name, m, f"turns {m.behind_row_end_m:.2f} m back among the rows"))
        elif m.headland_needed_m > headland.width_m:
            out.append((name, m, f"needs {m.headland_needed_m:.2f} m"))
        else:
            out.append((name, m, ""))
    return out


def choose_turn(start: Pose2D, goal: Pose2D, headland: Headland, mode: SteeringMode = SteeringMode.TWO_WD,
                config: TurnPlannerConfig = TurnPlannerConfig()) -> Manoeuvre:
    """The fastest manoeuvre from ``start`` (where the row ended) to ``goal`` (the next side's entry) that fits.

    ``mode`` is the steering mode the robot follows the rows in (before and after the turn).  Raises
    :class:`ConfigError` naming what every candidate would need when none fits (a plan whose headland is too
    narrow for this robot).
    """
    check_instance(headland, "headland", Headland)
    options = turn_options(start, goal, headland, mode, config)
    fits = [m for _, m, why in options if m is not None and not why]
    if fits:
        return min(fits, key=lambda m: m.time_s)
    length, width = config.footprint
    reasons = "; ".join(f"{name} {why}" for name, _, why in options)
    raise ConfigError(f"no headland turn fits a {headland.width_m:.2f} m headland ({reasons}; footprint "
                      f"{length:.2f} x {width:.2f} m, margin {config.margin_m:.2f} m)")
