"""Row ends, headland turns and the whole block: visit every requested row side.

Not in the thesis (its robot follows one wall until stopped by hand).

* **Row end** (:class:`RowEndDetector`): the canopy is gone for longer than a
  gap of missing vines can be.  Measured by the *distance travelled* (from
  odometry) since the last plane, not by time, so slowing down in a gap never
  turns it into an end: default ``max_gap_m = 3.0`` plus ``margin_m = 1.0``.
  Because the mission knows each side's end from its map, a loss of the
  canopy within ``expected_end_tolerance_m`` (1 m) of that end is taken as
  the end after ``min_blind_m`` (1 m): the turn then starts 1 m into the
  headland instead of 4 m (``expected_end_tolerance_m=None``: camera only),
  and a loss more than ``max_early_end_m`` (3 m) before it is never an end
  (the camera may just not see a face that came too close; the tracking
  controller searches for it and otherwise stops at its blind limit).
  The end is located at the last measured pose, projected on the face line,
  plus ``end_offset_m`` (the camera sees the canopy until its edge leaves the
  crop; calibrate in the simulator).
* **Headland turn** (:func:`dubins_path`, :class:`PathFollower`): the
  shortest forward-only path of bounded curvature (Dubins 1957) from the
  pose where the end was detected to an *entry pose* ``entry_length_m``
  before the next side's start, on its desired line.  The radius is
  ``turn_radius_factor`` (1.1) times the smallest the steering allows
  (``T/2 + L/tan 30°`` = 1.59 m in 2wd, 0.94 m in 4wd), so the follower
  (pure pursuit on the sampled path, odometry pose) keeps a margin.  A plain
  U-turn of radius ``spacing / 2`` = 1.25 m is tighter than 2wd allows, and
  the two faces of one 2.5 m alley are only 0.85 m apart: Dubins then gives
  a bulb turn (RLR / LRL) reaching about 5.2 m into the headland from a
  start 1 m in; a turn into the next alley (3.35 m shift) needs about 3.5 m.
* **Mission** (:class:`Mission`): phases ``enter`` (drive along the side's
  line by odometry until the camera sees the face), ``follow`` (the tracking
  controller), ``turn`` (path following) and ``done``; says which row side it
  is on and where each row end was found.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np

from vinerow.checks import check_choice, check_instance, check_positive
from vinerow.config import RobotGeometry
from vinerow.control.interface import ControlInputs, ControlOutput
from vinerow.control.safety import SafetyConfig, obstacle_danger
from vinerow.control.tracking import STEERING_MODES, TrackingConfig, TrackingController, curvature_limit_per_m
from vinerow.errors import ConfigError, InputError
from vinerow.geometry import pose_step
from vinerow.records import (
    STOP_COMMAND,
    Decision,
    FloatArray,
    MissionPhase,
    Pose2D,
    RowEstimate,
    SteeringMode,
    StopCause,
    VelocityCommand,
    WallMeasurement,
    WallSide,
    wall_side_sign,
)

TWO_PI = 2.0 * math.pi


def _mod2pi(a: float) -> float:
    return a % TWO_PI


# --- row sides ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class RowSide:
    """One canopy face to follow, in the odometry (or world) frame.

    The robot drives from ``start_m`` to ``end_m`` with the face on its
    ``wall_side``, at ``distance_m`` from it.
    """

    start_m: tuple[float, float]
    end_m: tuple[float, float]
    wall_side: WallSide = WallSide.RIGHT
    distance_m: float = 0.6  # B.4 line 14: d_des
    name: str = ""

    def __post_init__(self) -> None:
        pts = (*self.start_m, *self.end_m)
        if len(self.start_m) != 2 or len(self.end_m) != 2 or not all(math.isfinite(v) for v in pts):
            raise ConfigError(f"RowSide {self.name!r}: start_m and end_m must be two finite numbers each")
        if math.hypot(self.end_m[0] - self.start_m[0], self.end_m[1] - self.start_m[1]) < 1.0:
            raise ConfigError(f"RowSide {self.name!r}: start and end must be at least 1 m apart")
        check_choice(self.wall_side, f"RowSide {self.name!r}: wall_side", WallSide)
        check_positive(self.distance_m, f"RowSide {self.name!r}: distance_m")

    @property
    def length_m(self) -> float:
        return math.hypot(self.end_m[0] - self.start_m[0], self.end_m[1] - self.start_m[1])

    @property
    def direction(self) -> FloatArray:
        """Unit vector from start to end."""
        d = np.subtract(self.end_m, self.start_m).astype(np.float64)
        return d / np.linalg.norm(d)

    @property
    def heading_rad(self) -> float:
        u = self.direction
        return math.atan2(u[1], u[0])

    @property
    def left(self) -> FloatArray:
        """Unit normal of the face line, to the left of the driving direction."""
        u = self.direction
        return np.array([-u[1], u[0]])

    def line_point(self, s_m: float) -> FloatArray:
        """The point of the desired driving line at arc length ``s_m`` from the start (face offset inward)."""
        # face on the right: drive to its left
        offset = wall_side_sign(self.wall_side) * self.distance_m
        return np.asarray(self.start_m, dtype=np.float64) + s_m * self.direction + offset * self.left

    def progress_m(self, x_m: float, y_m: float) -> float:
        """Arc length of a point's projection on the face line."""
        return float((np.array([x_m, y_m]) - np.asarray(self.start_m)) @ self.direction)

    def offset_m(self, x_m: float, y_m: float) -> float:
        """Signed distance of a point from the face line, positive to the left of the driving direction."""
        return float((np.array([x_m, y_m]) - np.asarray(self.start_m)) @ self.left)

    def face_point(self, s_m: float) -> tuple[float, float]:
        p = np.asarray(self.start_m, dtype=np.float64) + s_m * self.direction
        return float(p[0]), float(p[1])


# --- Dubins paths -------------------------------------------------------------------------------


def _words(a: float, b: float, d: float) -> list[tuple[str, tuple[float, float, float]]]:
    """Candidate (word, normalised segment lengths) for the six Dubins words (Shkel & Lumelsky 2001)."""
    sa, sb, ca, cb = math.sin(a), math.sin(b), math.cos(a), math.cos(b)
    cab = math.cos(a - b)
    out: list[tuple[str, tuple[float, float, float]]] = []
    p2 = 2 + d * d - 2 * cab + 2 * d * (sa - sb)  # LSL
    if p2 >= 0:
        tmp = math.atan2(cb - ca, d + sa - sb)
        out.append(("LSL", (_mod2pi(-a + tmp), math.sqrt(p2), _mod2pi(b - tmp))))
    p2 = 2 + d * d - 2 * cab + 2 * d * (sb - sa)  # RSR
    if p2 >= 0:
        tmp = math.atan2(ca - cb, d - sa + sb)
        out.append(("RSR", (_mod2pi(a - tmp), math.sqrt(p2), _mod2pi(-b + tmp))))
    p2 = -2 + d * d + 2 * cab + 2 * d * (sa + sb)  # LSR
    if p2 >= 0:
        p = math.sqrt(p2)
        tmp = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
        out.append(("LSR", (_mod2pi(-a + tmp), p, _mod2pi(-b + tmp))))
    p2 = d * d - 2 + 2 * cab - 2 * d * (sa + sb)  # RSL
    if p2 >= 0:
        p = math.sqrt(p2)
        tmp = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
        out.append(("RSL", (_mod2pi(a - tmp), p, _mod2pi(b - tmp))))
    tmp = (6 - d * d + 2 * cab + 2 * d * (sa - sb)) / 8  # RLR
    if abs(tmp) <= 1:
        p = _mod2pi(TWO_PI - math.acos(tmp))
        t = _mod2pi(a - math.atan2(ca - cb, d - sa + sb) + p / 2)
        out.append(("RLR", (t, p, _mod2pi(a - b - t + p))))
    tmp = (6 - d * d + 2 * cab + 2 * d * (sb - sa)) / 8  # LRL
    if abs(tmp) <= 1:
        p = _mod2pi(TWO_PI - math.acos(tmp))
        t = _mod2pi(-a - math.atan2(ca - cb, d + sa - sb) + p / 2)
        out.append(("LRL", (t, p, _mod2pi(b - a - t + p))))
    return out


def _integrate(start: Pose2D, word: str, lengths_m: tuple[float, float, float], radius_m: float,
               step_m: float) -> FloatArray:
    """Sample a path of three segments: rows ``(x, y, yaw, curvature)``."""
    x, y, yaw = start.x_m, start.y_m, start.yaw_rad
    rows = [(x, y, yaw, 0.0)]
    for kind, length in zip(word, lengths_m, strict=True):
        kappa = {"L": 1.0 / radius_m, "R": -1.0 / radius_m, "S": 0.0}[kind]
        n = max(1, math.ceil(length / step_m))
        h = length / n
        for _ in range(n):
            if kappa == 0.0:
                x += h * math.cos(yaw)
                y += h * math.sin(yaw)
            else:
                new_yaw = yaw + kappa * h
                x += (math.sin(new_yaw) - math.sin(yaw)) / kappa
                y -= (math.cos(new_yaw) - math.cos(yaw)) / kappa
                yaw = new_yaw
            rows.append((x, y, yaw, kappa))
    return np.array(rows, dtype=np.float64)


@dataclass(frozen=True)
class Path:
    """A sampled planar path: ``points`` rows are ``(x_m, y_m, yaw_rad, curvature_per_m)``."""

    word: str
    length_m: float
    points: FloatArray

    @property
    def arc_lengths_m(self) -> FloatArray:
        d = np.hypot(np.diff(self.points[:, 0]), np.diff(self.points[:, 1]))
        return np.concatenate([[0.0], np.cumsum(d)])


def dubins_path(start: Pose2D, goal: Pose2D, radius_m: float, step_m: float = 0.05) -> Path:
    """Shortest forward path of curvature at most ``1/radius_m`` from ``start`` to ``goal``.

    Each candidate word is integrated and kept only if it really ends at the
    goal (so a numerically degenerate formula can never be chosen).
    """
    check_positive(radius_m, "radius_m")
    check_positive(step_m, "step_m")
    for pose in (start, goal):
        if not all(math.isfinite(v) for v in (pose.x_m, pose.y_m, pose.yaw_rad)):
            raise InputError("dubins_path: poses must be finite")
    dx, dy = goal.x_m - start.x_m, goal.y_m - start.y_m
    d = math.hypot(dx, dy) / radius_m
    theta = _mod2pi(math.atan2(dy, dx)) if d > 0 else 0.0
    a, b = _mod2pi(start.yaw_rad - theta), _mod2pi(goal.yaw_rad - theta)
    best: Path | None = None
    for word, lengths in sorted(_words(a, b, d), key=lambda w: sum(w[1])):
        seg = (lengths[0] * radius_m, lengths[1] * radius_m, lengths[2] * radius_m)
        pts = _integrate(start, word, seg, radius_m, step_m)
        end = pts[-1]
        yaw_err = abs((end[2] - goal.yaw_rad + math.pi) % TWO_PI - math.pi)
        if math.hypot(end[0] - goal.x_m, end[1] - goal.y_m) < 1e-6 * max(1.0, d * radius_m) + 1e-6 and yaw_err < 1e-6:
            best = Path(word, float(sum(seg)), pts)
            break
    if best is None:
        raise InputError("dubins_path: no path found (degenerate poses)")
    return best


# --- path following -----------------------------------------------------------------------------


@dataclass(frozen=True)
class TurnConfig:
    """Headland turn planning and following (vinerow design)."""

    speed_mps: float = 0.4  # forward speed along the turn path
    mode: SteeringMode = SteeringMode.TWO_WD  # 2wd: no mode change; 4wd: tighter, costs a change
    turn_radius_factor: float = 1.1  # path radius / smallest radius the steering allows
    follower: str = "feedforward"  # "feedforward" (path curvature + error feedback) or "pure_pursuit"
    preview_s: float = 0.5  # feedforward: path curvature taken this far ahead (steering swing, 10 Hz tick)
    k_psi_per_m: float = 2.5  # feedforward: heading gain on curvature
    k_e_per_m: float = 1.0  # feedforward: lateral error -> reference heading
    lookahead_m: float = 0.7  # pure pursuit look-ahead distance (and the nearest-sample search window)
    # the path ends this far before the next side's start (in the headland): a straight lead-in on which the robot
    # settles after the last arc (0.5 m left it 8-12 deg and 0.1 m off at the hand-over in the block scenario; with
    # 1.5 m a turn that ended 14 deg off still overshot the line by 0.10 m at the face's start, block seed 10)
    entry_length_m: float = 2.0
    handover_m: float = 0.3  # hand over to tracking when this close to the path end and the face is seen
    handover_heading_deg: float = 15.0  # ... and the seen face is within this angle (not a row end or a post)
    handover_distance_m: float = 0.4  # ... and within this of the set distance
    geometry: RobotGeometry = field(default_factory=RobotGeometry)  # wheelbase, track and steering lock (B.6)

    def __post_init__(self) -> None:
        for name in ("speed_mps", "lookahead_m", "entry_length_m", "handover_m",
                     "k_psi_per_m", "k_e_per_m", "handover_heading_deg", "handover_distance_m"):
            check_positive(getattr(self, name), f"TurnConfig.{name}")
        if not (math.isfinite(self.turn_radius_factor) and self.turn_radius_factor >= 1.0):
            raise ConfigError(f"TurnConfig.turn_radius_factor must be >= 1, got {self.turn_radius_factor!r}")
        check_choice(self.mode, "TurnConfig.mode", STEERING_MODES)
        check_choice(self.follower, "TurnConfig.follower", ("feedforward", "pure_pursuit"))
        check_positive(self.preview_s, "TurnConfig.preview_s", allow_zero=True)
        check_instance(self.geometry, "TurnConfig.geometry", RobotGeometry)

    @property
    def max_curvature_per_m(self) -> float:
        return curvature_limit_per_m(self.mode, self.geometry)

    @property
    def radius_m(self) -> float:
        return self.turn_radius_factor / self.max_curvature_per_m


class PathFollower:
    """Follows a sampled path with odometry poses.

    ``follower="feedforward"`` (default): the path's own curvature, previewed
    ``preview_s`` ahead (the vehicle needs time to swing its wheels from one
    lock to the other), plus the tracking controller's law on the path-frame
    errors: ``kappa = kappa_path(s + v preview) + k_psi (sin(psi_ref) - sin(psi))``,
    ``psi_ref = -atan(k_e e)``.  ``"pure_pursuit"``: an arc through the point
    ``lookahead_m`` ahead on the path (Coulter 1992; cuts corners, about 9 deg
    of heading error at the end of a bulb turn).
    """

    def __init__(self, path: Path, config: TurnConfig) -> None:
        self.path = path
        self.config = config
        self._s = path.arc_lengths_m
        self._i = 0

    @property
    def remaining_m(self) -> float:
        return float(self._s[-1] - self._s[self._i])

    def errors(self, pose: Pose2D) -> tuple[float, float]:
        """Lateral (m, + = left of the path) and heading (rad) error at the nearest sample."""
        p = self.path.points[self._i]
        dx, dy = pose.x_m - p[0], pose.y_m - p[1]
        e = -dx * math.sin(p[2]) + dy * math.cos(p[2])
        psi = (pose.yaw_rad - p[2] + math.pi) % TWO_PI - math.pi
        return e, psi

    def step(self, pose: Pose2D, speed_mps: float | None = None) -> VelocityCommand:
        c = self.config
        v = speed_mps if speed_mps is not None else c.speed_mps
        pts = self.path.points
        # nearest sample, searching forward only (a path may cross itself in a loop)
        window = max(2, int(2.0 * c.lookahead_m / max(1e-3, float(self._s[-1]) / max(1, len(pts) - 1))))
        hi = min(len(pts), self._i + window)
        seg = pts[self._i:hi]
        d2 = (seg[:, 0] - pose.x_m) ** 2 + (seg[:, 1] - pose.y_m) ** 2
        self._i += int(np.argmin(d2))
        if c.follower == "feedforward":
            e, psi = self.errors(pose)
            j = int(np.searchsorted(self._s, self._s[self._i] + v * c.preview_s))
            kappa_ff = float(pts[j, 3]) if j < len(pts) else 0.0
            approach = math.radians(30.0)
            psi_ref = -max(-approach, min(approach, math.atan(c.k_e_per_m * e)))
            kappa = kappa_ff + c.k_psi_per_m * (math.sin(psi_ref) - math.sin(psi))
            k_max = c.max_curvature_per_m
            kappa = max(-k_max, min(k_max, kappa))
            return VelocityCommand(vx_mps=v, vy_mps=0.0, wz_radps=v * kappa)
        target_s = self._s[self._i] + c.lookahead_m
        j = int(np.searchsorted(self._s, target_s))
        if j < len(pts):
            tx, ty = pts[j, 0], pts[j, 1]
        else:  # beyond the end: extend along the final heading
            over = target_s - self._s[-1]
            tx = pts[-1, 0] + over * math.cos(pts[-1, 2])
            ty = pts[-1, 1] + over * math.sin(pts[-1, 2])
        return pure_pursuit(pose, tx, ty, v, c.max_curvature_per_m)


def pure_pursuit(
    pose: Pose2D, target_x: float, target_y: float, speed_mps: float, max_curvature: float
) -> VelocityCommand:
    """Arc through the target point: ``kappa = 2 sin(alpha) / l`` (alpha: bearing of the target)."""
    dx, dy = target_x - pose.x_m, target_y - pose.y_m
    dist = math.hypot(dx, dy)
    if dist < 1e-9:
        return VelocityCommand(vx_mps=speed_mps)
    alpha = math.atan2(dy, dx) - pose.yaw_rad
    kappa = 2.0 * math.sin(alpha) / dist
    kappa = max(-max_curvature, min(max_curvature, kappa))
    return VelocityCommand(vx_mps=speed_mps, vy_mps=0.0, wz_radps=speed_mps * kappa)


# --- row end detection --------------------------------------------------------------------------


@dataclass(frozen=True)
class RowEndConfig:
    """When the canopy has been gone long enough to be the end of the row."""

    max_gap_m: float = 3.0  # issue 5: gaps of missing vines up to 3 m are never an end
    margin_m: float = 1.0  # plus this: odometry error and the partial planes rejected at the gap edges (~0.4 m)
    # added to the last measured position along the row, calibrated in the simulator: partial planes are no
    # measurement (PipelineConfig.min_coverage), so the last plane is seen before the end (block and block_gaps,
    # seed 0; docs/control.md)
    end_offset_m: float = 0.15
    # map-aided early end: the canopy gone for min_blind_m within expected_end_tolerance_m of the side's known end
    expected_end_tolerance_m: float | None = 1.0  # None: camera and distance only
    min_blind_m: float = 1.0
    # map guard: the face lost while the side's known end is more than this far ahead is never the row end (a
    # turn from there would drive through the canopy); the tracking controller searches for the face and, failing
    # that, stops at its blind limit ("lost row").  block_gaps seed 4 once took a robot blinded by the face's
    # closeness 22 m before the end for the end (docs/control.md, "Gaps").  None: no guard
    max_early_end_m: float | None = 3.0
    face_heading_deg: float = 15.0  # a raw plane counts as "the face seen" within this angle ...
    face_distance_m: float = 0.25  # ... and this far from the set distance

    def __post_init__(self) -> None:
        check_positive(self.max_gap_m, "RowEndConfig.max_gap_m")
        check_positive(self.min_blind_m, "RowEndConfig.min_blind_m")
        tol = self.expected_end_tolerance_m
        if tol is not None and not (math.isfinite(tol) and tol >= 0):
            raise ConfigError(f"RowEndConfig.expected_end_tolerance_m must be >= 0 or None, got {tol!r}")
        if not (math.isfinite(self.margin_m) and self.margin_m >= 0):
            raise ConfigError(f"RowEndConfig.margin_m must be >= 0, got {self.margin_m!r}")
        early = self.max_early_end_m
        if early is not None and not (isinstance(early, (int, float)) and math.isfinite(early) and early >= 0):
            raise ConfigError(f"RowEndConfig.max_early_end_m must be >= 0 or None, got {early!r}")
        if not math.isfinite(self.end_offset_m):
            raise ConfigError("RowEndConfig.end_offset_m must be finite")

    @property
    def threshold_m(self) -> float:
        return self.max_gap_m + self.margin_m


class RowEndDetector:
    """Distance travelled (odometry) since the last plane; ``update`` says when the row has ended.

    Always: ``blind > max_gap_m + margin_m``, unless the map (``remaining_m``)
    says the end is more than ``max_early_end_m`` ahead.  With ``expected_end_tolerance_m``
    and a ``remaining_m`` (distance from the last plane to the side's known
    end, from the mission's map), also ``blind > min_blind_m`` when the last
    plane was seen within the tolerance of the end: the robot then turns
    about 1 m into the headland instead of 3.5 m.
    """

    def __init__(self, config: RowEndConfig = RowEndConfig()) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        self.blind_m = 0.0
        self.last_seen: Pose2D | None = None
        self._prev: Pose2D | None = None

    def update(self, pose: Pose2D, measured: bool, remaining_m: float | None = None) -> bool:
        """``remaining_m``: known distance from the last measured pose to the side's end (None: unknown)."""
        c = self.config
        if self._prev is not None:
            self.blind_m += pose_step(self._prev, pose)[0]
        self._prev = pose
        if measured:
            self.blind_m = 0.0
            self.last_seen = pose
            return False
        if self.last_seen is None:
            return False
        if c.max_early_end_m is not None and remaining_m is not None and remaining_m > c.max_early_end_m:
            return False  # the map says the end is still far ahead: a gap, or the camera cannot see the face
        if self.blind_m > c.threshold_m:
            return True
        tol = c.expected_end_tolerance_m
        return tol is not None and remaining_m is not None and remaining_m <= tol and self.blind_m > c.min_blind_m


# --- the mission --------------------------------------------------------------------------------


@dataclass(frozen=True)
class MissionConfig:
    """The row sides to visit, in order, and how to follow, end and turn."""

    sides: tuple[RowSide, ...]
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    row_end: RowEndConfig = field(default_factory=RowEndConfig)
    turn: TurnConfig = field(default_factory=TurnConfig)
    enter_speed_mps: float = 0.3  # speed along a side's line before the camera sees its face
    # row anchoring: while the face is seen, the odometry is corrected towards the map so that the robot's yaw and
    # its offset from the side's line are what the camera measures (odometry drifts sideways with its yaw error:
    # 1.2 m over a 250 m row in the simulator, enough to turn into the next row's canopy); the correction follows
    # the measurement over this much travel (the face wiggles about the mapped line by up to ~0.1 m on 4-28 m
    # wavelengths; odometry drifts by ~5 mm per metre); None: off
    anchor_length_m: float | None = 10.0
    # entering a side, the face fills the camera's view only after the robot has driven ~0.3 m along it; partial
    # planes (the pipeline's entry_min_coverage) are accepted before that and over this much of the side, so the
    # robot measures the face, and corrects a map line that is off, before it reaches it (docs/control.md)
    entry_zone_m: float = 1.0

    def __post_init__(self) -> None:
        if self.anchor_length_m is not None:
            check_positive(self.anchor_length_m, "MissionConfig.anchor_length_m")
        check_positive(self.entry_zone_m, "MissionConfig.entry_zone_m")
        if not isinstance(self.sides, tuple) or not self.sides or not all(isinstance(s, RowSide) for s in self.sides):
            raise ConfigError("MissionConfig.sides must be a non-empty tuple of RowSide")
        for s in self.sides:
            if s.wall_side != self.tracking.wall_side:
                raise ConfigError(
                    f"RowSide {s.name!r} has the wall on the {s.wall_side}, but the camera (tracking.wall_side) "
                    f"looks {self.tracking.wall_side}"
                )
        check_positive(self.enter_speed_mps, "MissionConfig.enter_speed_mps")


@dataclass(frozen=True)
class RowEnd:
    """Where a row side's end was found: arc length along its face and the face point (odom frame)."""

    row_side: int
    progress_m: float
    point_m: tuple[float, float]
    detected_at: Pose2D


class MapAnchoring(Protocol):
    """The map-from-odometry correction the mission plans in (``estimation.localisation.RowAnchoring`` is one).

    Control may not import estimation: the caller (``pipeline.CONTROLLERS``'s mission factory) passes it in.
    """

    @property
    def theta_rad(self) -> float: ...

    @property
    def correction(self) -> Pose2D: ...

    def to_map(self, pose: Pose2D) -> Pose2D: ...

    def observe(self, pose_map: Pose2D, line: RowSide, estimate: RowEstimate | None, moved_m: float) -> None: ...

    def reset(self) -> None: ...


class Mission:
    """Follow each row side in turn: ``step(ControlInputs) -> ControlOutput`` (a ``RowController``).

    Needs ``inputs.pose`` (odometry) with every step; its outputs carry the
    row side, the phase and ``reset_filter``.  ``anchoring`` corrects the
    odometry towards the map while a face is seen (row anchoring,
    ``estimation.localisation.RowAnchoring(config.anchor_length_m)``).
    """

    def __init__(self, config: MissionConfig, anchoring: MapAnchoring) -> None:
        check_instance(config, "config", MissionConfig)
        tracking = config.tracking
        need = config.row_end.threshold_m + 1.0
        if tracking.safety.max_blind_distance_m < need:
            # the row-end detector must fire before the controller's own blind stop
            tracking = replace(tracking, safety=replace(tracking.safety, max_blind_distance_m=need))
        # no re-acquisition gate inside a mission (ReacquireConfig.after_m = None).
        # What that switches off (TrackingController.step): planes after a blind stretch need not agree with the
        # dead-reckoned state, and the tracker takes the raw plane only without a filter, not also while the
        # filter rejects it.  Why: on entering a side the tracker starts from the first plane it sees, often a
        # partial one (entry_min_coverage) or one the freshly reset filter started on, a few cm and degrees off;
        # with the gate, every later plane of the true face then "disagreed" with that dead reckoning, and the
        # robot stopped with "lost row" after some headland turns of the block scenario.  A single row's gap is
        # different: the state before it comes from metres of good planes.  The mission's gaps are guarded by the
        # CV filter's chi-square gate, the partial-plane check, the map's row direction and the row-end detector.
        tracking = replace(tracking, reacquire=replace(tracking.reacquire, after_m=None))
        self.config = replace(config, tracking=tracking)
        self.tracker = TrackingController(self.config.tracking)
        self.detector = RowEndDetector(self.config.row_end)
        self.anchoring = anchoring
        self.reset()

    def reset(self) -> None:
        """Start the mission again from its first side, with no row anchoring."""
        self.tracker.reset()
        self.detector.reset()
        self.anchoring.reset()
        self.side_index: int | None = 0
        self.phase = MissionPhase.ENTER
        self.row_ends: list[RowEnd] = []
        self._follower: PathFollower | None = None
        self._enter_m = 0.0
        self._prev_pose: Pose2D | None = None
        self._last_s: float | None = None
        self._pending_reset = False

    @property
    def safety(self) -> SafetyConfig:
        return self.config.tracking.safety

    @property
    def entering(self) -> bool:
        """True while the robot enters a side: phase ``enter``, or ``follow`` within ``entry_zone_m`` of its start.

        The pipeline then accepts planes that cover only part of the camera's view (the face's first metre).
        """
        if self.phase == MissionPhase.ENTER:
            return True
        side = self.side
        if self.phase != MissionPhase.FOLLOW or side is None or self._prev_pose is None:
            return False
        pose = self.to_map(self._prev_pose)
        return side.progress_m(pose.x_m, pose.y_m) < self.config.entry_zone_m

    @property
    def correction(self) -> Pose2D:
        """The map-from-odometry correction the row anchoring has applied so far (x, y, yaw)."""
        return self.anchoring.correction

    def to_map(self, pose: Pose2D) -> Pose2D:
        """An odometry pose in the map frame of the sides (with the row anchoring's correction)."""
        return self.anchoring.to_map(pose)

    @property
    def side(self) -> RowSide | None:
        return None if self.side_index is None else self.config.sides[self.side_index]

    def _measured(self, estimate: RowEstimate | None, wall: WallMeasurement | None) -> bool:
        if estimate is not None:
            return bool(estimate.measured)
        return wall is not None

    def _face_seen(self, estimate: RowEstimate | None, wall: WallMeasurement | None, side: RowSide,
                   max_heading_deg: float | None = None, max_distance_m: float | None = None) -> bool:
        """A measurement that looks like the side's face: near the set distance, nearly parallel."""
        if not self._measured(estimate, wall):
            return False
        if estimate is not None:
            d, h = estimate.distance_m, estimate.heading_deg
        elif wall is not None:
            d, h = wall.distance_m, wall.heading_deg
        else:
            return False
        t = self.config.turn
        hmax = t.handover_heading_deg if max_heading_deg is None else max_heading_deg
        dmax = t.handover_distance_m if max_distance_m is None else max_distance_m
        return abs(h) < hmax and abs(d - side.distance_m) < dmax

    def _check(self, inputs: ControlInputs) -> Pose2D:
        """The odometry pose of a step, after the checks on it and on the stamp."""
        pose, stamp_s = inputs.pose, inputs.stamp_s
        if pose is None:
            raise InputError("the mission controller needs the odometry pose with every frame")
        if not isinstance(pose, Pose2D) or not all(math.isfinite(v) for v in (pose.x_m, pose.y_m, pose.yaw_rad)):
            raise InputError("Mission.step needs a finite Pose2D")
        if not math.isfinite(stamp_s) or (self._last_s is not None and stamp_s < self._last_s):
            raise InputError(f"Mission.step: stamp {stamp_s!r} is not finite or goes backwards")
        self._last_s = float(stamp_s)
        return pose

    def step(self, inputs: ControlInputs) -> ControlOutput:
        estimate, wall = inputs.estimate, inputs.wall
        odom = self._check(inputs)  # the tracker dead-reckons on the raw odometry (no jumps); the rest uses the map
        moved = 0.0 if self._prev_pose is None else pose_step(self._prev_pose, odom)[0]
        self._prev_pose = odom
        pose = self.to_map(odom)
        side = self.side
        blocked, cause = obstacle_danger(inputs.obstacle_ahead_m, self.config.tracking.safety)
        if cause is not None and self.phase != MissionPhase.DONE:
            return self._out(STOP_COMMAND, Decision.STOP, blocked, self.phase, cause)
        if side is None or self.phase == MissionPhase.DONE:
            return ControlOutput(STOP_COMMAND, Decision.STOP, "mission complete: every row side followed",
                                 StopCause.MISSION_COMPLETE, None, MissionPhase.DONE)
        i = self.side_index
        assert i is not None
        face = self._face_seen(estimate, wall, side)
        if self.phase == MissionPhase.TURN:
            assert self._follower is not None
            fol = self._follower
            if fol.remaining_m <= self.config.turn.handover_m and face:
                return self._begin_follow(inputs, pose, "turn done, face seen")
            if fol.remaining_m <= 1e-6:
                self.phase = MissionPhase.ENTER
                self._enter_m = 0.0
            else:
                cmd = fol.step(pose)
                return self._out(cmd, Decision.TURN, f"headland turn ({fol.path.word}) into row side {i}: "
                                 f"{fol.remaining_m:.2f} m to go", MissionPhase.TURN)
        if self.phase == MissionPhase.ENTER:
            self._enter_m += moved
            if face:
                return self._begin_follow(inputs, pose, "face seen")
            limit = self.config.turn.entry_length_m + self.config.tracking.safety.max_blind_distance_m
            if self._enter_m > limit:
                self.phase = MissionPhase.STOPPED
                return self._out(STOP_COMMAND, Decision.STOP, f"row side {i} not found after {self._enter_m:.1f} m: "
                                 "stop", MissionPhase.STOPPED, StopCause.SIDE_NOT_FOUND)
            s_now = side.progress_m(pose.x_m, pose.y_m)
            target = side.line_point(s_now + self.config.turn.lookahead_m)
            cmd = pure_pursuit(pose, float(target[0]), float(target[1]), self.config.enter_speed_mps,
                               self.config.turn.max_curvature_per_m)
            return self._out(cmd, Decision.SLOW, f"entering row side {i}: waiting for its face", MissionPhase.ENTER)
        if self.phase == MissionPhase.STOPPED:
            return self._out(STOP_COMMAND, Decision.STOP, "stopped: row side not found", MissionPhase.STOPPED,
                             StopCause.SIDE_NOT_FOUND)
        return self._follow(inputs, pose, moved, side, i)

    def _follow(self, inputs: ControlInputs, pose: Pose2D, moved: float, side: RowSide, i: int) -> ControlOutput:
        """Phase ``follow``: the row end, the anchoring, then the tracking controller."""
        wall = inputs.wall
        seen = self.detector.last_seen
        remaining = None
        if seen is not None:
            remaining = side.length_m - side.progress_m(seen.x_m, seen.y_m)
        # the row end is where the *face* was last seen: the raw plane, near the set distance and parallel
        # (planes of the canopy's end face or of posts at the row end do not count, however the filter took them)
        face_now = self._face_seen(None, wall, side, self.config.row_end.face_heading_deg,
                                   self.config.row_end.face_distance_m) if wall is not None else False
        ended = self.detector.update(pose, face_now, remaining)
        if ended:
            return self._row_end(pose)
        if face_now:
            self.anchoring.observe(pose, side, inputs.estimate, moved)
            # the map's row in the odometry frame
            self.tracker.set_row_direction(side.heading_rad - self.anchoring.theta_rad)
        out = self.tracker.step(inputs)
        return self._out(out.command, out.decision, f"row side {i}: {out.reason}", MissionPhase.FOLLOW, out.cause)

    def _begin_follow(self, inputs: ControlInputs, pose: Pose2D, why: str) -> ControlOutput:
        self.phase = MissionPhase.FOLLOW
        self._follower = None
        self.detector.reset()
        self.detector.update(pose, True)
        self.tracker.reset()
        side = self.side
        if side is not None:
            # gaps: dead-reckon along the mapped side (in the odometry frame the tracker works in)
            self.tracker.set_row_direction(side.heading_rad - self.anchoring.theta_rad)
        out = self.tracker.step(inputs)
        return self._out(out.command, out.decision, f"row side {self.side_index}: {why}; {out.reason}",
                         MissionPhase.FOLLOW, out.cause)

    def _row_end(self, pose: Pose2D) -> ControlOutput:
        i = self.side_index
        side = self.side
        assert i is not None
        assert side is not None
        seen = self.detector.last_seen or pose
        s_end = side.progress_m(seen.x_m, seen.y_m) + self.config.row_end.end_offset_m
        self.row_ends.append(RowEnd(i, s_end, side.face_point(s_end), pose))
        if i + 1 >= len(self.config.sides):
            self.side_index = None
            self.phase = MissionPhase.DONE
            return ControlOutput(STOP_COMMAND, Decision.STOP, f"row side {i} ended at {s_end:.2f} m: mission complete",
                                 StopCause.MISSION_COMPLETE, None, MissionPhase.DONE)
        nxt = self.config.sides[i + 1]
        entry = nxt.line_point(-self.config.turn.entry_length_m)
        goal = Pose2D(float(entry[0]), float(entry[1]), nxt.heading_rad)
        path = dubins_path(pose, goal, self.config.turn.radius_m)
        self._follower = PathFollower(path, self.config.turn)
        self.side_index = i + 1
        self.phase = MissionPhase.TURN
        self._pending_reset = True
        cmd = self._follower.step(pose)
        return self._out(cmd, Decision.TURN,
                         f"row side {i} ended at {s_end:.2f} m (no canopy for {self.detector.blind_m:.2f} m); "
                         f"turning ({path.word}, {path.length_m:.1f} m) into row side {i + 1}", MissionPhase.TURN)

    def _out(self, cmd: VelocityCommand, decision: Decision, reason: str, phase: MissionPhase,
             cause: StopCause | None = None) -> ControlOutput:
        reset = self._pending_reset
        self._pending_reset = False
        return ControlOutput(cmd, decision, reason, cause, self.side_index, phase, reset)
