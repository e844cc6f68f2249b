"""One camera frame through the whole row follower: plane -> wall -> filter -> controller.

``RowPipeline`` is the object the simulator, ``vinerow replay`` and the ROS
motion node share (docs/architecture.md, "Data flow"):

    cloud (camera optical frame)
      -> perception.plane.fit_plane         Plane, or "no measurement" (InvalidCloud / PlaneNotFound)
      -> geometry.wall_from_plane           WallMeasurement in base_link
      -> sanity checks                      tilted planes, too few inliers, absurd distances
      -> estimation.filters                 RowEstimate (thesis KF, CV KF, or none)
      -> control.<controller>               VelocityCommand + Decision + reason

A frame that gives no plane never raises: it becomes ``wall=None`` with the
reason in ``FrameResult.error``, the filter predicts, and the controller
slows and eventually stops.  Configuration errors and broken inputs that are
not a camera frame's fault (time going backwards) still raise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vinerow.config import CameraMount
from vinerow.control.output import ControlOutput
from vinerow.control.rows import Mission, MissionConfig
from vinerow.control.safety import SafetyConfig, wall_danger
from vinerow.control.thesis import ThesisController, ThesisControllerConfig
from vinerow.control.tracking import TrackingConfig, TrackingController
from vinerow.control.wallfollow import WallFollower, WallFollowerConfig
from vinerow.errors import ConfigError, InputError, InvalidCloud, PlaneNotFound
from vinerow.estimation.filters import ConstantVelocityKalman, CVKalmanConfig, ThesisKalman, ThesisKalmanConfig
from vinerow.geometry import Transform, wall_from_plane
from vinerow.perception.laser import region_minima
from vinerow.perception.plane import PlaneConfig, fit_plane
from vinerow.perception.quality import QualityConfig, plane_quality
from vinerow.records import Decision, Plane, Pose2D, RowEstimate, VelocityCommand, WallMeasurement

FILTERS = ("thesis", "cv", "none")
CONTROLLERS = ("thesis", "tracking", "mission")


@dataclass(frozen=True)
class PipelineConfig:
    """Every setting of the row follower; defaults reproduce the thesis chain (issue 3)."""

    plane: PlaneConfig = field(default_factory=PlaneConfig)  # B.3 crop and RANSAC
    mount: CameraMount = field(default_factory=CameraMount)  # camera optical frame -> base_link
    filter: str = "thesis"  # "thesis" (B.7) | "cv" (constant velocity, gated) | "none" (raw walls, as B.4)
    controller: str = "thesis"  # "thesis" (B.4) | "tracking" | "mission" (tracking + row ends + headland turns)
    thesis_filter: ThesisKalmanConfig = field(default_factory=ThesisKalmanConfig)
    cv_filter: CVKalmanConfig = field(default_factory=CVKalmanConfig)
    thesis_controller: ThesisControllerConfig = field(default_factory=ThesisControllerConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    mission: MissionConfig | None = None  # required for controller="mission"
    min_inliers: int = 200  # a plane with fewer inliers is "no measurement" (not in the thesis)
    max_wall_tilt_deg: float = 30.0  # a plane whose normal is further than this from horizontal is not a wall
    # a plane whose inliers cover less than this fraction of the view along the row is "no measurement"
    # (the edge of a gap: part of the face plus the end face behind it; docs/control.md, "Gaps"); None: off
    min_coverage: float | None = 0.75
    # the same while the mission enters a row side (Mission.entering): the face's start fills only part of the view
    # for the first ~0.3 m, and a map line that is off by a few cm must be corrected before the robot reaches it
    entry_min_coverage: float | None = 0.25
    # threshold_m is replaced by plane.threshold_m and up_camera by the mount's vertical
    quality: QualityConfig = field(default_factory=QualityConfig)

    def __post_init__(self) -> None:
        if self.filter not in FILTERS:
            raise ConfigError(f"PipelineConfig.filter must be one of {FILTERS}, got {self.filter!r}")
        if self.controller not in CONTROLLERS:
            raise ConfigError(f"PipelineConfig.controller must be one of {CONTROLLERS}, got {self.controller!r}")
        if self.controller == "mission" and not isinstance(self.mission, MissionConfig):
            raise ConfigError("PipelineConfig.controller='mission' needs PipelineConfig.mission (a MissionConfig)")
        if isinstance(self.min_inliers, bool) or not isinstance(self.min_inliers, int) or self.min_inliers < 3:
            raise ConfigError(f"PipelineConfig.min_inliers must be an integer >= 3, got {self.min_inliers!r}")
        if not 0 < self.max_wall_tilt_deg <= 90:
            raise ConfigError(f"PipelineConfig.max_wall_tilt_deg must be in (0, 90], got {self.max_wall_tilt_deg!r}")
        for name in ("min_coverage", "entry_min_coverage"):
            value = getattr(self, name)
            if value is not None and not (isinstance(value, (int, float)) and not isinstance(value, bool)
                                          and 0.0 <= value <= 1.0):
                raise ConfigError(f"PipelineConfig.{name} must be in [0, 1] or None, got {value!r}")
        for name, kind in (("quality", QualityConfig), ("plane", PlaneConfig), ("mount", CameraMount),
                           ("thesis_filter", ThesisKalmanConfig),
                           ("cv_filter", CVKalmanConfig), ("thesis_controller", ThesisControllerConfig),
                           ("tracking", TrackingConfig)):
            if not isinstance(getattr(self, name), kind):
                raise ConfigError(f"PipelineConfig.{name} must be a {kind.__name__}")
        side = (self.mission.tracking if self.controller == "mission" and self.mission is not None
                else self.tracking).wall_side
        if self.filter == "cv" and self.controller != "thesis" and self.cv_filter.wall_side != side:
            raise ConfigError(f"PipelineConfig.cv_filter.wall_side is {self.cv_filter.wall_side!r} but the controller "
                              f"follows a wall on the {side}")

    @property
    def safety(self) -> SafetyConfig:
        """The safety limits of the selected controller."""
        if self.controller == "thesis":
            return self.thesis_controller.safety
        if self.controller == "mission" and self.mission is not None:
            return self.mission.tracking.safety
        return self.tracking.safety


@dataclass(frozen=True)
class FrameResult:
    """Everything one frame produced; ``error`` says why it gave no usable measurement ("" if it did)."""

    stamp_s: float
    plane: Plane | None
    wall: WallMeasurement | None
    estimate: RowEstimate | None
    command: VelocityCommand
    decision: Decision
    reason: str
    error: str
    row_side: int | None = None  # mission only: index of the row side being followed or turned into
    phase: str = ""  # mission only: "follow", "turn", "done", ...
    coverage: float | None = None  # fraction of the view along the row covered by the plane's inliers


class RowPipeline:
    """The row follower, one frame at a time (pure: time and randomness come in)."""

    def __init__(self, config: PipelineConfig = PipelineConfig(), rng: np.random.Generator | None = None) -> None:
        if not isinstance(config, PipelineConfig):
            raise ConfigError(f"config must be a PipelineConfig, got {type(config).__name__}")
        self.config = config
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self.camera_to_base = Transform.from_mount(config.mount)
        up = self.camera_to_base.inverse().apply_vector(np.array([0.0, 0.0, 1.0]))  # base_link's up, camera frame
        self._quality = replace(config.quality, threshold_m=config.plane.threshold_m,
                                up_camera=(float(up[0]), float(up[1]), float(up[2])))
        self.last_coverage: float | None = None
        self.reset()

    def reset(self) -> None:
        """Fresh filter and controller (a new run)."""
        c = self.config
        self._last_s: float | None = None
        self._phase = ""
        self.filter: ThesisKalman | ConstantVelocityKalman | None = None
        if c.filter == "thesis":
            self.filter = ThesisKalman(c.thesis_filter)
        elif c.filter == "cv":
            self.filter = ConstantVelocityKalman(c.cv_filter)
        tracking = c.tracking
        if c.filter == "thesis":
            # the thesis filter's covariance is not in physical units (Q, R tuned by hand): do not slow on it
            tracking = replace(tracking, slow_sigma_m=None)
        self.controller: ThesisController | TrackingController | Mission
        if c.controller == "thesis":
            self.controller = ThesisController(c.thesis_controller)
        elif c.controller == "tracking":
            self.controller = TrackingController(tracking)
        else:
            assert c.mission is not None
            mission = c.mission
            if c.filter == "thesis":
                mission = replace(mission, tracking=replace(mission.tracking, slow_sigma_m=None))
            self.controller = Mission(mission)

    def reset_filter(self) -> None:
        """Forget the filter's state only (for example when a new row side starts)."""
        if self.filter is not None:
            self.filter.reset()

    # --- the stages -------------------------------------------------------------------------

    def fit(self, points: NDArray[np.floating], stamp_s: float) -> tuple[Plane | None, WallMeasurement | None, str]:
        """Plane and wall of one cloud, or ``(None, None, why)``."""
        self.last_coverage = None
        try:
            plane = fit_plane(points, self.config.plane, self._rng)
        except (InvalidCloud, PlaneNotFound) as exc:
            return None, None, f"{type(exc).__name__}: {exc}"
        wall, error = self._wall(plane, stamp_s)
        min_cov = self.config.min_coverage
        if min_cov is not None and isinstance(self.controller, Mission) and self.controller.entering:
            entry = self.config.entry_min_coverage
            min_cov = min_cov if entry is None else min(min_cov, entry)
        if wall is not None and min_cov is not None:
            q = plane_quality(points, plane, self.config.plane.crop, self._quality)
            self.last_coverage = q.coverage
            if q.coverage < min_cov:
                return plane, None, f"partial plane: inliers cover {q.coverage:.2f} of the view < {min_cov:g}"
        return plane, wall, error

    def _wall(self, plane: Plane, stamp_s: float) -> tuple[WallMeasurement | None, str]:
        c = self.config
        if plane.inliers < c.min_inliers:
            return None, f"plane has {plane.inliers} inliers < {c.min_inliers}: no measurement"
        try:
            wall = wall_from_plane(plane, self.camera_to_base, stamp_s)
        except InputError as exc:
            return None, f"bad plane: {exc}"
        tilt = math.degrees(math.asin(min(1.0, abs(float(wall.normal_base[2])))))
        if tilt > c.max_wall_tilt_deg:
            return None, f"plane normal {tilt:.1f} deg from horizontal > {c.max_wall_tilt_deg:g}: not a wall"
        return wall, ""

    def process_cloud(
        self,
        points: NDArray[np.floating],
        stamp_s: float,
        pose: Pose2D | None = None,
        obstacle_ahead_m: float | None = None,
    ) -> FrameResult:
        """A camera frame ``(H, W, 3)`` or ``(N, 3)`` in the camera optical frame -> command.

        ``pose`` (odometry, base_link in odom) is needed by the mission controller only.
        ``obstacle_ahead_m``: free distance ahead from a forward sensor, if any (the side
        camera cannot see the robot's path); closer than the safety limit stops the robot.
        """
        self._check_stamp(stamp_s)
        plane, wall, error = self.fit(points, stamp_s)
        result = self._run(plane, wall, error, float(stamp_s), pose, obstacle_ahead_m)
        return replace(result, coverage=self.last_coverage)

    def process_wall(
        self,
        wall: WallMeasurement | None,
        stamp_s: float,
        pose: Pose2D | None = None,
        obstacle_ahead_m: float | None = None,
    ) -> FrameResult:
        """A wall already measured elsewhere (the ROS motion node's ``wall`` message), or None."""
        self._check_stamp(stamp_s)
        if wall is not None and not isinstance(wall, WallMeasurement):
            raise InputError(f"wall must be a WallMeasurement or None, got {type(wall).__name__}")
        error = "" if wall is not None else "no wall measurement"
        return self._run(None, wall, error, float(stamp_s), pose, obstacle_ahead_m)

    def _check_stamp(self, stamp_s: float) -> None:
        if not isinstance(stamp_s, (int, float)) or not math.isfinite(stamp_s):
            raise InputError(f"stamp must be a finite number of seconds, got {stamp_s!r}")
        if self._last_s is not None and stamp_s < self._last_s:
            raise InputError(f"time went backwards: frame stamp {stamp_s:.6f} s after {self._last_s:.6f} s")
        self._last_s = float(stamp_s)

    def _run(
        self,
        plane: Plane | None,
        wall: WallMeasurement | None,
        error: str,
        stamp_s: float,
        pose: Pose2D | None,
        obstacle_ahead_m: float | None = None,
    ) -> FrameResult:
        c = self.config
        usable = wall
        if wall is not None:
            reason, _ = wall_danger(wall, c.safety)
            if reason:
                usable = None  # the filter never sees absurd or dangerous walls; the controller does
                error = reason
        if self.filter is not None and self._phase in ("turn", "enter"):
            # no filter memory across a headland: while turning or entering, the estimate is the raw plane
            # (the planes seen in a turn are row ends and posts; their history would corrupt the next row)
            self.filter.reset()
        # the odometry pose, when given, makes the robot's own motion a known input of the CV filter's prediction
        estimate = self.filter.update(usable, stamp_s, odom=pose) if self.filter is not None else None
        row_side: int | None = None
        phase = ""
        if isinstance(self.controller, Mission):
            if pose is None:
                raise InputError("the mission controller needs the odometry pose with every frame")
            m = self.controller.step(estimate, wall, pose, stamp_s, obstacle_ahead_m)
            out = ControlOutput(m.command, m.decision, m.reason)
            row_side, phase = m.row_side, m.phase
            self._phase = phase
            if m.reset_filter:
                self.reset_filter()
        elif isinstance(self.controller, TrackingController):
            out = self.controller.step(estimate, wall, stamp_s, obstacle_ahead_m, odom=pose)
        else:
            out = self.controller.step(estimate, wall, stamp_s, obstacle_ahead_m)
        return FrameResult(
            stamp_s=stamp_s,
            plane=plane,
            wall=wall,
            estimate=estimate,
            command=out.command,
            decision=out.decision,
            reason=out.reason,
            error=error,
            row_side=row_side,
            phase=phase,
        )


class LaserWallFollower:
    """The thesis laser wall follower (B.1) on raw scans: region minima, then :class:`WallFollower`.

    Call :meth:`process_scan` when a scan arrives and :meth:`tick` at the
    follower's 20 Hz rate (``follower.period_s``) to get the command.
    """

    def __init__(self, config: WallFollowerConfig = WallFollowerConfig()) -> None:  # noqa: B008
        self.follower = WallFollower(config)

    def process_scan(self, ranges: ArrayLike, stamp_s: float) -> ControlOutput:
        c = self.follower.config
        self.follower.update_regions(region_minima(ranges, c.max_range_m, faithful=c.faithful), stamp_s)
        return self.follower.command(stamp_s)

    def tick(self, stamp_s: float) -> ControlOutput:
        return self.follower.command(stamp_s)
