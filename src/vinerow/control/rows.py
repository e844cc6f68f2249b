"""Row ends, headland turns and the whole block: visit every row side of a plan, learning the rows on the way.

Not in the thesis (its robot follows one wall until stopped by hand).

* **Row end** (:class:`RowEndDetector`): the canopy is gone for longer than a
  gap of missing vines can be.  Measured by the *distance travelled* (from
  odometry) since the last plane, not by time, so slowing down in a gap never
  turns it into an end: default ``max_gap_m = 3.0`` plus ``margin_m = 1.0``.
  When the mission expects the side's end (the plan's end points or row
  length, else the side just driven), a loss of the canopy within
  ``expected_end_tolerance_m`` (1 m) of it is taken as the end after
  ``min_blind_m`` (1 m): the turn then starts 1 m into the headland instead
  of 4 m (``expected_end_tolerance_m=None``: camera only), and a loss more
  than ``max_early_end_m`` (3 m) plus the expectation's uncertainty before it
  is never an end (the camera may just not see a face that came too close;
  the tracking controller searches for it and otherwise stops at its blind
  limit).  The end is located at the last measured pose, projected on the
  learned face line, plus ``end_offset_m`` (the camera sees the canopy until
  its edge leaves the crop; calibrate in the simulator).
* **Headland turn** (:func:`dubins_path`, :class:`PathFollower`): the
  shortest forward-only path of bounded curvature (Dubins 1957), chosen by
  :func:`choose_turn`, from the pose where the end was detected to an
  *entry pose* ``entry_length_m`` before the next side's expected start, on
  its expected line.  The radius is
  ``turn_radius_factor`` (1.1) times the smallest the steering allows
  (``T/2 + L/tan 30°`` = 1.59 m in 2wd, 0.94 m in 4wd), so the follower
  (pure pursuit on the sampled path, odometry pose) keeps a margin.  A plain
  U-turn of radius ``spacing / 2`` = 1.25 m is tighter than 2wd allows, and
  the two faces of one 2.5 m alley are only 0.85 m apart: Dubins then gives
  a bulb turn (RLR / LRL) reaching about 5.2 m into the headland from a
  start 1 m in; a turn into the next alley (3.35 m shift) needs about 3.5 m.
* **Rows learned while driving** (:class:`LearnedLine`): the mission gets a
  :class:`~vinerow.control.plan.BlockPlan`, never a map of the faces.  The
  followed face's line is measured from the planes and the odometry; the next
  side is expected where the plan's spacing puts it from the measured faces
  (chained from side to side) and taken when a face is seen within the plan's
  tolerance of it.
* **Mission** (:class:`Mission`): phases ``enter`` (drive along the side's
  expected line by odometry until the camera sees the face), ``follow`` (the
  tracking controller), ``turn`` (path following) and ``done``; says which
  row side it is on and where each row end was found.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np

from vinerow.checks import check_choice, check_instance, check_positive
from vinerow.config import RobotGeometry
from vinerow.control.interface import ControlInputs, ControlOutput
from vinerow.control.plan import BlockPlan, PlannedSide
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

    def update(self, pose: Pose2D, measured: bool, remaining_m: float | None = None,
               uncertainty_m: float = 0.0) -> bool:
        """``remaining_m``: expected distance from the last measured pose to the side's end (None: unknown).

        ``uncertainty_m``: how far that expectation may be off (a plan's row length, a row learned before):
        the guard then holds only while the end is more than ``max_early_end_m + uncertainty_m`` ahead.
        """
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
        if c.max_early_end_m is not None and remaining_m is not None \
                and remaining_m - uncertainty_m > c.max_early_end_m:
            return False  # the map says the end is still far ahead: a gap, or the camera cannot see the face
        if self.blind_m > c.threshold_m:
            return True
        tol = c.expected_end_tolerance_m
        return tol is not None and remaining_m is not None and remaining_m <= tol and self.blind_m > c.min_blind_m


# --- rows learned while driving -----------------------------------------------------------------


def face_point(pose: Pose2D, distance_m: float, heading_deg: float, wall_side: WallSide) -> tuple[float, float]:
    """The face point a wall measurement (distance, heading) shows from ``pose``: along the wall's normal.

    The face's direction is the robot's yaw minus the wall heading (the
    heading is the robot's yaw relative to the wall).
    """
    phi = pose.yaw_rad - math.radians(heading_deg)
    s = wall_side_sign(wall_side)
    return pose.x_m + s * distance_m * math.sin(phi), pose.y_m - s * distance_m * math.cos(phi)


class LearnedLine:
    """The followed face as the robot measured it: face points (map frame) and local straight fits.

    Each accepted plane gives a face point, ``distance_m`` from the robot
    along the wall's normal (the face's direction is the robot's yaw minus the
    wall's heading); the points are averaged over every ``step_m`` of travel.
    The line follows bends and curves: :meth:`fit` is a straight line through
    only the last ``window_m`` of it.
    """

    def __init__(self, wall_side: WallSide, step_m: float = 0.25) -> None:
        self.wall_side = wall_side
        self.step_m = step_m
        self.points: list[tuple[float, float]] = []
        self.first: tuple[float, float] | None = None  # the first face point seen
        self._sum = [0.0, 0.0]
        self._n = 0
        self._bin_m = 0.0

    def add(self, pose: Pose2D, distance_m: float, heading_deg: float, moved_m: float) -> tuple[float, float]:
        """Record the face point of one plane seen from ``pose`` (map frame) after ``moved_m``; return the point."""
        fx, fy = face_point(pose, distance_m, heading_deg, self.wall_side)
        if self.first is None:
            self.first = (fx, fy)
        self._bin_m += moved_m
        if self._n and self._bin_m >= self.step_m:
            self.points.append((self._sum[0] / self._n, self._sum[1] / self._n))
            self._sum, self._n, self._bin_m = [0.0, 0.0], 0, 0.0
        self._sum[0] += fx
        self._sum[1] += fy
        self._n += 1
        return fx, fy

    def all_points(self) -> FloatArray:
        """Every averaged point, the unfinished bin last, ``(N, 2)``."""
        pts = list(self.points)
        if self._n:
            pts.append((self._sum[0] / self._n, self._sum[1] / self._n))
        return np.asarray(pts, dtype=np.float64).reshape(-1, 2)

    @property
    def length_m(self) -> float:
        """Arc length of the measured face so far."""
        pts = self.all_points()
        return float(np.sum(np.hypot(np.diff(pts[:, 0]), np.diff(pts[:, 1])))) if len(pts) > 1 else 0.0

    def fit(self, window_m: float, first: bool = False) -> tuple[FloatArray, FloatArray] | None:
        """``(point, unit direction)`` of a straight fit through the last (``first``: the first) ``window_m``.

        The direction points the way the robot drove; None with less than 1 m of face.
        """
        pts = self.all_points()
        if first:
            pts = pts[::-1]
        if len(pts) < 2:
            return None
        step = np.hypot(np.diff(pts[:, 0]), np.diff(pts[:, 1]))
        back = np.concatenate([[0.0], np.cumsum(step[::-1])])[::-1]  # arc length from each point to the last
        inside = back <= window_m
        sel = pts[inside]
        if len(sel) < 2 or float(back[inside][0]) < min(1.0, window_m):
            return None
        centre = sel.mean(axis=0)
        _, _, vt = np.linalg.svd(sel - centre, full_matrices=False)
        u = vt[0]
        if float((sel[-1] - sel[0]) @ u) < 0:
            u = -u
        if first:
            u = -u
        return centre, u / float(np.linalg.norm(u))


def _local_side(centre: FloatArray, direction: FloatArray, wall_side: WallSide, distance_m: float) -> RowSide:
    """A straight :class:`RowSide` through ``centre`` along ``direction`` (a learned line's local fit)."""
    a, b = centre - direction, centre + direction
    return RowSide((float(a[0]), float(a[1])), (float(b[0]), float(b[1])), wall_side, distance_m)


def _left(u: FloatArray) -> FloatArray:
    return np.array([-u[1], u[0]])


def choose_turn(start: Pose2D, goal: Pose2D, headland_m: float, config: TurnConfig) -> Path:
    """The headland turn from the row end to the next side's entry pose (the one place the manoeuvre is chosen).

    Today: the Dubins path at ``config.radius_m`` (``headland_m``, the plan's
    headland width, is not used yet); a headland-aware planner replaces this.
    """
    return dubins_path(start, goal, config.radius_m)


# --- the mission --------------------------------------------------------------------------------


@dataclass(frozen=True)
class MissionConfig:
    """The block plan to visit, and how to follow, end, turn and learn the rows."""

    plan: BlockPlan
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    row_end: RowEndConfig = field(default_factory=RowEndConfig)
    turn: TurnConfig = field(default_factory=TurnConfig)
    enter_speed_mps: float = 0.3  # speed along a side's line before the camera sees its face
    # row anchoring: while the face is seen, the odometry is corrected towards the learned line of the side so that
    # the robot's yaw and offset from its last anchor_fit_m are what the camera measures; the correction follows
    # the measurement over this much travel; None: off
    anchor_length_m: float | None = 10.0
    anchor_fit_m: float = 4.0  # the learned line's straight fit the anchoring and the gap dead reckoning use
    # entering a side, the face fills the camera's view only after the robot has driven ~0.3 m along it; partial
    # planes (the pipeline's entry_min_coverage) are accepted before that and over this much of the side, so the
    # robot measures the face before it reaches it (docs/control.md)
    entry_zone_m: float = 1.0
    line_step_m: float = 0.25  # the learned line keeps one averaged face point per this much travel
    turn_fit_m: float = 5.0  # the row's direction at its end: a straight fit through its last metres
    # where a side's face really is across the block: the mean offset of its first metres from where it was
    # expected (chained from side to side, so the far headland's transit does not carry the odometry's drift)
    chain_fit_m: float = 2.0
    # the robot enters a side this much further from where the plan puts its face than the set distance.  A face
    # closer than expected is the dangerous case and the blind one (the D435 sees nothing nearer than 0.175 m, the
    # face 0.465 m from base_link; 0.26 m closer than expected touches the chassis), a farther one is seen up to
    # 1.29 m (the crop's 1 m depth).  0: the block's faces are within ~0.15 m of where the plan puts them, a face up
    # to 0.135 m closer is seen, a closer one is found by the search below; 0.1 m cost the block seed 0 entries of
    # up to 0.158 m (0.090 m with 0, docs/control.md).  Raise it for rows far more irregular than the plan says
    entry_offset_m: float = 0.0
    # not seen yet that far past the side's expected start: the entry line moves away from the face, this much per
    # metre driven, up to the plan's spacing tolerance (a face too close to see)
    search_after_m: float = 0.5
    search_rate: float = 0.25

    def __post_init__(self) -> None:
        check_instance(self.plan, "MissionConfig.plan", BlockPlan)
        if self.anchor_length_m is not None:
            check_positive(self.anchor_length_m, "MissionConfig.anchor_length_m")
        for name in ("entry_zone_m", "enter_speed_mps", "anchor_fit_m", "line_step_m", "turn_fit_m",
                     "chain_fit_m", "search_rate"):
            check_positive(getattr(self, name), f"MissionConfig.{name}")
        for name in ("entry_offset_m", "search_after_m"):
            check_positive(getattr(self, name), f"MissionConfig.{name}", allow_zero=True)
        if self.plan.first_face != self.tracking.wall_side:
            raise ConfigError(f"plan.first_face is {self.plan.first_face!r}, but the camera (tracking.wall_side) "
                              f"looks {self.tracking.wall_side}")

    def sides(self) -> tuple[PlannedSide, ...]:
        """The plan's row sides in visiting order, at the tracking distance."""
        return self.plan.sides(self.tracking.d_des_m)


@dataclass(frozen=True)
class RowEnd:
    """Where a row side's end was found (odometry / map frame of the mission).

    ``progress_m``: the measured face's length, from where it was first seen
    to the end (along the row); ``point_m``: the end's face point; ``seen_stamp_s``: when the face
    was last seen; the end is ``beyond_m`` further along the row than the
    robot was then.
    """

    row_side: int
    progress_m: float
    point_m: tuple[float, float]
    detected_at: Pose2D
    seen_stamp_s: float = math.nan
    beyond_m: float = 0.0


@dataclass
class _Side:
    """What the mission knows about one row side: the plan's, where it expected it, what it measured."""

    planned: PlannedSide
    line: RowSide  # the expected straight line (map frame), start at the expected start of the face
    across: FloatArray  # the plan frame's +y in the map frame here (the direction the block's rows succeed in)
    face_y_expected_m: float  # where the face was expected across the block
    learned: LearnedLine
    face_y_m: float | None = None  # where it was measured (chained)
    length_prior: tuple[float, float] | None = None  # (expected length from the side's start, uncertainty)
    end_prior: tuple[FloatArray, float] | None = None  # (expected end point in the map, uncertainty)
    end_progress_m: float | None = None  # its length as measured: from the first sighting to the end found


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
    """Follow each row side of a plan in turn: ``step(ControlInputs) -> ControlOutput`` (a ``RowController``).

    Needs ``inputs.pose`` (odometry) with every step; its outputs carry the
    row side, the phase and ``reset_filter``.  The plan frame is the first
    pose it gets.  It learns each side's line from the camera while
    following it, and looks for the next side where the plan's spacing puts
    it from that line.  ``anchoring`` corrects the odometry towards the
    learned line while a face is seen (row anchoring,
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
        # CV filter's chi-square gate, the partial-plane check, the learned row direction and the row-end detector.
        tracking = replace(tracking, reacquire=replace(tracking.reacquire, after_m=None))
        self.config = replace(config, tracking=tracking)
        self.planned = self.config.sides()
        self.tracker = TrackingController(self.config.tracking)
        self.detector = RowEndDetector(self.config.row_end)
        self.anchoring = anchoring
        self.reset()

    def reset(self) -> None:
        """Start the mission again from its first side, with no row anchoring and nothing learned."""
        self.tracker.reset()
        self.detector.reset()
        self.anchoring.reset()
        self.side_index: int | None = 0
        self.phase = MissionPhase.ENTER
        self.row_ends: list[RowEnd] = []
        self.known: list[_Side] = []
        self._origin: Pose2D | None = None
        self._follower: PathFollower | None = None
        self._enter_m = 0.0
        self._prev_pose: Pose2D | None = None
        self._last_s: float | None = None
        self._seen_s = math.nan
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
        """An odometry pose in the mission's map frame (with the row anchoring's correction)."""
        return self.anchoring.to_map(pose)

    @property
    def side(self) -> RowSide | None:
        """The expected line of the side being entered or followed (None when done)."""
        if self.side_index is None or self.side_index >= len(self.known):
            return None
        return self.known[self.side_index].line

    @property
    def distance_m(self) -> float:
        return self.config.tracking.d_des_m

    # --- the plan in the map frame ---------------------------------------------------------------

    def _plan_to_map(self, x_m: float, y_m: float) -> FloatArray:
        o = self._origin
        assert o is not None
        c, sn = math.cos(o.yaw_rad), math.sin(o.yaw_rad)
        p = self.to_map(Pose2D(o.x_m + c * x_m - sn * y_m, o.y_m + sn * x_m + c * y_m, o.yaw_rad))
        return np.array([p.x_m, p.y_m])

    def _first_side(self, odom: Pose2D) -> None:
        """Side 0 from the start pose: its face ``distance_m`` to the camera's side, along the robot's heading."""
        self._origin = odom
        p = self.planned[0]
        start = self._plan_to_map(0.0, p.face_y_m)
        yaw = self.to_map(odom).yaw_rad
        u = np.array([math.cos(yaw), math.sin(yaw)])
        self.known.append(self._make_side(p, start, u, _left(u), p.face_y_m))

    def _make_side(self, p: PlannedSide, start: FloatArray, u: FloatArray, across: FloatArray,
                   face_y_m: float) -> _Side:
        plan = self.config.plan
        length = plan.row_length_m if plan.row_length_m is not None else 100.0
        end = start + max(length, 1.0) * u
        line = RowSide((float(start[0]), float(start[1])), (float(end[0]), float(end[1])),
                       self.config.tracking.wall_side, self.distance_m, p.name)
        side = _Side(p, line, across, face_y_m, LearnedLine(self.config.tracking.wall_side, self.config.line_step_m))
        if plan.row_end_points is not None:
            ends = [self._plan_to_map(*q) for q in plan.row_end_points[p.row]]
            far = max(ends, key=lambda q: float((q - start) @ u))
            side.end_prior = (far, plan.end_uncertainty_m)
        elif plan.row_length_m is not None:
            side.length_prior = (plan.row_length_m, plan.row_length_uncertainty_m)
        elif self.known:
            last = self.known[-1]
            if last.end_progress_m is not None:  # rows of a block are about as long as their neighbours
                side.length_prior = (last.end_progress_m, plan.row_length_uncertainty_m)
        return side

    def _measured_face_y(self, side: _Side) -> float:
        """Where ``side``'s face is across the block: expected + the mean offset of its first ``chain_fit_m``."""
        pts = side.learned.all_points()
        if len(pts) == 0:
            return side.face_y_expected_m
        start = np.asarray(side.line.start_m)
        along = (pts - start) @ side.line.direction
        first = pts[along <= along.min() + self.config.chain_fit_m]
        return side.face_y_expected_m + float(np.mean((first - start) @ side.across))

    def _next_side(self, end_point: FloatArray, direction: FloatArray) -> _Side:
        """The next side, where the plan puts it from the measured sides (``end_point``, ``direction``: this one's)."""
        i = self.side_index
        assert i is not None
        cur = self.known[i]
        cur.face_y_m = self._measured_face_y(cur)
        nxt = self.planned[i + 1]
        # the measured side nearest to it across the block, and the plan's spacing from there
        ref = min(reversed(self.known), key=lambda s: abs(s.planned.face_y_m - nxt.face_y_m))
        assert ref.face_y_m is not None
        expected = ref.face_y_m + (nxt.face_y_m - ref.planned.face_y_m)
        across = cur.planned.direction * _left(direction)
        start = end_point + (expected - cur.face_y_m) * across
        u = direction * float(nxt.direction * cur.planned.direction)
        return self._make_side(nxt, start, u, across, expected)

    # --- one step -----------------------------------------------------------------------------------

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

    def _face_expected(self, estimate: RowEstimate | None, wall: WallMeasurement | None, pose: Pose2D,
                       side: RowSide) -> bool:
        """A nearly parallel face within the plan's spacing tolerance of where the side's face is expected."""
        if not self._measured(estimate, wall):
            return False
        src = estimate if estimate is not None else wall
        assert src is not None
        if abs(src.heading_deg) >= self.config.turn.handover_heading_deg:
            return False
        fx, fy = face_point(pose, src.distance_m, src.heading_deg, side.wall_side)
        return abs(side.offset_m(fx, fy)) < self.config.plan.spacing_tolerance_m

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
        if self._origin is None:
            self._first_side(odom)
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
        if self.phase == MissionPhase.TURN:
            assert self._follower is not None
            fol = self._follower
            if fol.remaining_m <= self.config.turn.handover_m and self._face_expected(estimate, wall, pose, side):
                return self._begin_follow(inputs, pose, "turn done, face seen")
            if fol.remaining_m <= 1e-6:
                self.phase = MissionPhase.ENTER
                self._enter_m = 0.0
            else:
                cmd = fol.step(pose)
                return self._out(cmd, Decision.TURN, f"headland turn ({fol.path.word}) into row side {i}: "
                                 f"{fol.remaining_m:.2f} m to go", MissionPhase.TURN)
        if self.phase == MissionPhase.ENTER:
            return self._enter(inputs, pose, moved, side, i)
        if self.phase == MissionPhase.STOPPED:
            return self._out(STOP_COMMAND, Decision.STOP, "stopped: row side not found", MissionPhase.STOPPED,
                             StopCause.SIDE_NOT_FOUND)
        return self._follow(inputs, pose, moved, self.known[i], i)

    def _enter(self, inputs: ControlInputs, pose: Pose2D, moved: float, side: RowSide, i: int) -> ControlOutput:
        """Phase ``enter``: along the expected line until a face is seen within the plan's tolerance of it."""
        self._enter_m += moved
        if self._face_expected(inputs.estimate, inputs.wall, pose, side):
            return self._begin_follow(inputs, pose, "face seen")
        limit = self.config.turn.entry_length_m + self.config.tracking.safety.max_blind_distance_m
        if self._enter_m > limit:
            self.phase = MissionPhase.STOPPED
            return self._out(STOP_COMMAND, Decision.STOP, f"row side {i} not found after {self._enter_m:.1f} m "
                             f"within {self.config.plan.spacing_tolerance_m:g} m of where the plan puts it: stop",
                             MissionPhase.STOPPED, StopCause.SIDE_NOT_FOUND)
        s_now = side.progress_m(pose.x_m, pose.y_m)
        target = self._entry_point(side, s_now + self.config.turn.lookahead_m, s_now)
        cmd = pure_pursuit(pose, float(target[0]), float(target[1]), self.config.enter_speed_mps,
                           self.config.turn.max_curvature_per_m)
        return self._out(cmd, Decision.SLOW, f"entering row side {i}: waiting for its face", MissionPhase.ENTER)

    def _entry_point(self, side: RowSide, s_m: float, progress_m: float) -> FloatArray:
        """The point at ``s_m`` of the line the robot enters on: ``entry_offset_m`` out, more while it searches."""
        c = self.config
        extra = c.entry_offset_m + min(c.plan.spacing_tolerance_m,
                                       c.search_rate * max(0.0, progress_m - c.search_after_m))
        return side.line_point(s_m) + wall_side_sign(side.wall_side) * extra * side.left

    def _row_direction(self, known: _Side) -> float:
        """The row's direction in the odometry frame the tracker works in: the learned line's, else the expected."""
        fit = known.learned.fit(self.config.anchor_fit_m)
        heading = known.line.heading_rad if fit is None else math.atan2(fit[1][1], fit[1][0])
        return heading - self.anchoring.theta_rad

    def _remaining(self, known: _Side) -> tuple[float | None, float]:
        """The expected distance from the last sighting to the side's end, and its uncertainty (None: no prior)."""
        seen = self.detector.last_seen
        if seen is None:
            return None, 0.0
        if known.end_prior is not None:
            point, sigma = known.end_prior
            return float((point - np.array([seen.x_m, seen.y_m])) @ known.line.direction), sigma
        first = known.learned.first
        if known.length_prior is not None and first is not None:
            length, sigma = known.length_prior
            return length - float((np.array([seen.x_m, seen.y_m]) - first) @ known.line.direction), sigma
        return None, 0.0

    def _follow(self, inputs: ControlInputs, pose: Pose2D, moved: float, known: _Side, i: int) -> ControlOutput:
        """Phase ``follow``: learn the line, the row end, the anchoring, then the tracking controller."""
        wall = inputs.wall
        side = known.line
        remaining, sigma = self._remaining(known)
        # the row end is where the *face* was last seen: the raw plane, near the set distance and parallel
        # (planes of the canopy's end face or of posts at the row end do not count, however the filter took them)
        face_now = self._face_seen(None, wall, side, self.config.row_end.face_heading_deg,
                                   self.config.row_end.face_distance_m) if wall is not None else False
        ended = self.detector.update(pose, face_now, remaining, sigma)
        if ended:
            return self._row_end(pose)
        if face_now and wall is not None:
            self._seen_s = inputs.stamp_s
            known.learned.add(pose, wall.distance_m, wall.heading_deg, moved)
            fit = known.learned.fit(self.config.anchor_fit_m)
            if fit is not None and known.learned.length_m >= self.config.anchor_fit_m:
                local = _local_side(fit[0], fit[1], side.wall_side, side.distance_m)
                self.anchoring.observe(pose, local, inputs.estimate, moved)
            self.tracker.set_row_direction(self._row_direction(known))
        out = self.tracker.step(inputs)
        return self._out(out.command, out.decision, f"row side {i}: {out.reason}", MissionPhase.FOLLOW, out.cause)

    def _begin_follow(self, inputs: ControlInputs, pose: Pose2D, why: str) -> ControlOutput:
        self.phase = MissionPhase.FOLLOW
        self._follower = None
        self.detector.reset()
        self.detector.update(pose, True)
        self._seen_s = inputs.stamp_s
        self.tracker.reset()
        i = self.side_index
        if i is not None:
            # gaps: dead-reckon along the expected side (in the odometry frame the tracker works in)
            self.tracker.set_row_direction(self._row_direction(self.known[i]))
        out = self.tracker.step(inputs)
        return self._out(out.command, out.decision, f"row side {self.side_index}: {why}; {out.reason}",
                         MissionPhase.FOLLOW, out.cause)

    def _row_end(self, pose: Pose2D) -> ControlOutput:
        i = self.side_index
        assert i is not None
        known = self.known[i]
        seen = self.detector.last_seen or pose
        offset = self.config.row_end.end_offset_m
        fit = known.learned.fit(self.config.turn_fit_m)
        centre, u = (np.asarray(known.line.start_m), known.line.direction) if fit is None else fit
        seen_xy = np.array([seen.x_m, seen.y_m])
        # the face point beside the last sighting, plus the offset along the row
        face_seen = centre + float((seen_xy - centre) @ u) * u
        end_point = face_seen + offset * u
        # the face's length: from where it was first seen to its end
        first = known.learned.first
        s_end = (float((end_point - np.asarray(first)) @ known.line.direction) if first is not None
                 else known.line.progress_m(float(end_point[0]), float(end_point[1])))
        known.end_progress_m = s_end
        self.row_ends.append(RowEnd(i, s_end, (float(end_point[0]), float(end_point[1])), pose, self._seen_s,
                                    offset))
        if i + 1 >= len(self.planned):
            self.side_index = None
            self.phase = MissionPhase.DONE
            return ControlOutput(STOP_COMMAND, Decision.STOP, f"row side {i} ended at {s_end:.2f} m: mission complete",
                                 StopCause.MISSION_COMPLETE, None, MissionPhase.DONE)
        nxt = self._next_side(end_point, u)
        self.known.append(nxt)
        entry = self._entry_point(nxt.line, -self.config.turn.entry_length_m, -self.config.turn.entry_length_m)
        goal = Pose2D(float(entry[0]), float(entry[1]), nxt.line.heading_rad)
        path = choose_turn(pose, goal, self.config.plan.headland_m, self.config.turn)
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
