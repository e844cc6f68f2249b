"""One camera frame through the whole row follower: plane -> wall -> filter -> controller.

``RowPipeline`` is the object the simulator, ``vinerow replay`` and the ROS
motion node share (docs/architecture.md, "Data flow"):

    cloud (camera optical frame)
      -> perception.plane.fit_plane         Plane, or "no measurement" (InvalidCloud / PlaneNotFound)
      -> geometry.wall_from_plane           WallMeasurement in base_link
      -> sanity checks                      tilted planes, too few inliers, absurd distances
      -> estimation.filters                 RowEstimate (thesis KF, CV KF, or none)
      -> control.<controller>               VelocityCommand + Decision + reason (+ stop cause, mission phase)

The filter and the controller are chosen by name from the registries
:data:`FILTERS` and :data:`CONTROLLERS` (``name -> factory(PipelineConfig)``);
the simulator, the command line and the ROS motion node read the same
registries, and every controller is called alike
(``control.interface.RowController``: ``step(ControlInputs) -> ControlOutput``).

A frame that gives no plane never raises: it becomes ``wall=None`` with the
reason in ``FrameResult.error``, the filter predicts, and the controller
slows and eventually stops.  Configuration errors and broken inputs that are
not a camera frame's fault (time going backwards) still raise.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Generic, Literal, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vinerow.checks import check_in_range, check_instance, check_integer
from vinerow.config import CameraMount
from vinerow.control.interface import ControlInputs, ControlOutput, RowController
from vinerow.control.rows import Mission, MissionConfig
from vinerow.control.safety import FrameMonitor, wall_danger
from vinerow.control.thesis import ThesisController, ThesisControllerConfig
from vinerow.control.tracking import TrackingConfig, TrackingController
from vinerow.control.wallfollow import WallFollower, WallFollowerConfig
from vinerow.errors import ConfigError, InputError, InvalidCloud, PlaneNotFound
from vinerow.estimation.filters import (
    ConstantVelocityKalman,
    CVKalmanConfig,
    RowFilter,
    ThesisKalman,
    ThesisKalmanConfig,
)
from vinerow.estimation.localisation import RowAnchoring
from vinerow.geometry import Transform, wall_from_plane
from vinerow.perception.degenerate import check_plane_support
from vinerow.perception.laser import region_minima
from vinerow.perception.plane import PlaneConfig, fit_plane
from vinerow.perception.quality import QualityConfig, plane_coverage
from vinerow.records import (
    STOP_COMMAND,
    ControllerName,
    Decision,
    FilterName,
    MissionPhase,
    Plane,
    Pose2D,
    RowEstimate,
    StopCause,
    VelocityCommand,
    WallMeasurement,
)

T = TypeVar("T")


class Registry(Generic[T]):
    """Names -> factories that build a ``T`` from a :class:`PipelineConfig` (one registry per kind).

    ``needs_map`` marks the entries that follow a map of row sides
    (``PipelineConfig.mission``): the whole-block mission, which ``vinerow
    compare`` (single rows) does not run.
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._factories: dict[str, Callable[[PipelineConfig], T]] = {}
        self._needs_map: set[str] = set()

    def register(self, name: str, factory: Callable[[PipelineConfig], T], needs_map: bool = False) -> None:
        """Add ``name``; a name is registered once (``unregister`` it first to replace it)."""
        if not isinstance(name, str) or not name:
            raise ConfigError(f"a {self.kind} name must be a non-empty string, got {name!r}")
        if name in self._factories:
            raise ConfigError(f"{self.kind} {name!r} is already registered")
        self._factories[name] = factory
        if needs_map:
            self._needs_map.add(name)

    def unregister(self, name: str) -> None:
        self.check(name)
        del self._factories[name]
        self._needs_map.discard(name)

    def names(self, needs_map: bool | None = None) -> tuple[str, ...]:
        """Every registered name, in registration order (only those with or without a map if ``needs_map``)."""
        return tuple(n for n in self._factories if needs_map is None or (n in self._needs_map) == needs_map)

    def needs_map(self, name: str) -> bool:
        return name in self._needs_map

    def __contains__(self, name: object) -> bool:
        return name in self._factories

    def check(self, name: str, field: str | None = None) -> str:
        """``name`` if registered, else :class:`ConfigError` naming the known ones (and ``field``, if given)."""
        if not isinstance(name, str) or name not in self._factories:
            where = f"{field}: " if field else ""
            known = ", ".join(self._factories)
            raise ConfigError(f"{where}unknown {self.kind} {name!r}; known {self.kind}s: {known}")
        return name

    def create(self, name: str, config: PipelineConfig) -> T:
        return self._factories[self.check(name)](config)


@dataclass(frozen=True)
class PipelineConfig:
    """Every setting of the row follower; defaults reproduce the thesis chain (issue 3)."""

    plane: PlaneConfig = field(default_factory=PlaneConfig)  # B.3 crop and RANSAC
    mount: CameraMount = field(default_factory=CameraMount)  # camera optical frame -> base_link
    filter: str = FilterName.THESIS  # a name in FILTERS: thesis (B.7), cv (constant velocity, gated), none (as B.4)
    # a name in CONTROLLERS: thesis (B.4), tracking, mission (tracking + row ends + headland turns)
    controller: str = ControllerName.THESIS
    thesis_filter: ThesisKalmanConfig = field(default_factory=ThesisKalmanConfig)
    cv_filter: CVKalmanConfig = field(default_factory=CVKalmanConfig)
    thesis_controller: ThesisControllerConfig = field(default_factory=ThesisControllerConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    mission: MissionConfig | None = None  # required by a controller that needs a map (controller="mission")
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
        FILTERS.check(self.filter, "PipelineConfig.filter")
        CONTROLLERS.check(self.controller, "PipelineConfig.controller")
        if CONTROLLERS.needs_map(self.controller) and not isinstance(self.mission, MissionConfig):
            raise ConfigError(f"PipelineConfig.controller={self.controller!r} needs PipelineConfig.mission "
                              "(a MissionConfig)")
        check_integer(self.min_inliers, "PipelineConfig.min_inliers", minimum=3)
        check_in_range(self.max_wall_tilt_deg, "PipelineConfig.max_wall_tilt_deg", 0.0, 90.0, low_open=True)
        for name in ("min_coverage", "entry_min_coverage"):
            value = getattr(self, name)
            if value is not None:
                check_in_range(value, f"PipelineConfig.{name} (or None)", 0.0, 1.0)
        for name, kind in (("quality", QualityConfig), ("plane", PlaneConfig), ("mount", CameraMount),
                           ("thesis_filter", ThesisKalmanConfig),
                           ("cv_filter", CVKalmanConfig), ("thesis_controller", ThesisControllerConfig),
                           ("tracking", TrackingConfig)):
            check_instance(getattr(self, name), f"PipelineConfig.{name}", kind)
        side = (self.mission.tracking if self.mission is not None and CONTROLLERS.needs_map(self.controller)
                else self.tracking).wall_side
        if (self.filter == FilterName.CV and self.controller != ControllerName.THESIS
                and self.cv_filter.wall_side != side):
            raise ConfigError(f"PipelineConfig.cv_filter.wall_side is {self.cv_filter.wall_side!r} but the controller "
                              f"follows a wall on the {side}")


def _slow_on_sigma(config: PipelineConfig, tracking: TrackingConfig) -> TrackingConfig:
    """The tracking settings for the chosen filter.

    The thesis filter's covariance is not in physical units (Q, R tuned by hand): do not slow on it.
    """
    return replace(tracking, slow_sigma_m=None) if config.filter == FilterName.THESIS else tracking


def _thesis_controller(config: PipelineConfig) -> RowController:
    return ThesisController(config.thesis_controller)


def _tracking_controller(config: PipelineConfig) -> RowController:
    return TrackingController(_slow_on_sigma(config, config.tracking))


def _mission_controller(config: PipelineConfig) -> RowController:
    mission = check_instance(config.mission, "PipelineConfig.mission", MissionConfig)
    return Mission(replace(mission, tracking=_slow_on_sigma(config, mission.tracking)),
                   RowAnchoring(mission.anchor_length_m))


def _thesis_filter(config: PipelineConfig) -> RowFilter | None:
    return ThesisKalman(config.thesis_filter)


def _cv_filter(config: PipelineConfig) -> RowFilter | None:
    return ConstantVelocityKalman(config.cv_filter)


def _no_filter(config: PipelineConfig) -> RowFilter | None:
    return None  # the controller gets the raw walls, as B.4


CONTROLLERS: Registry[RowController] = Registry("controller")
CONTROLLERS.register(ControllerName.THESIS, _thesis_controller)
CONTROLLERS.register(ControllerName.TRACKING, _tracking_controller)
CONTROLLERS.register(ControllerName.MISSION, _mission_controller, needs_map=True)
FILTERS: Registry[RowFilter | None] = Registry("filter")
FILTERS.register(FilterName.THESIS, _thesis_filter)
FILTERS.register(FilterName.CV, _cv_filter)
FILTERS.register(FilterName.NONE, _no_filter)


# FrameResult.error -> a short stable key, for counting the frames without a usable wall by reason
# (the ROS plane node's diagnostics); the prefixes are those of the messages RowPipeline writes
ERROR_KINDS: tuple[tuple[str, str], ...] = (
    ("InvalidCloud:", "invalid_cloud"),
    ("PlaneNotFound:", "no_plane"),
    ("plane has ", "few_inliers"),
    ("bad plane:", "bad_plane"),
    ("plane normal ", "tilted"),
    ("partial plane:", "partial"),
    ("no wall measurement", "no_wall"),
)


def error_kind(error: str) -> str:
    """The kind of a :attr:`FrameResult.error` (a key of :data:`ERROR_KINDS`, "other", or "" for no error)."""
    if not error:
        return ""
    return next((kind for prefix, kind in ERROR_KINDS if error.startswith(prefix)), "other")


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
    phase: MissionPhase | Literal[""] = ""  # mission only ("" otherwise)
    coverage: float | None = None  # fraction of the view along the row covered by the plane's inliers
    cause: StopCause | None = None  # why the controller stopped (decision STOP), else None


def _check_support(points: NDArray[np.floating], plane: Plane, config: PlaneConfig, sample: int = 4096) -> None:
    """:func:`check_plane_support` on every n-th point (at most ``sample``), confirmed on the whole cloud before a
    refusal: the spread of a wall shows in a few thousand points, and a full pass per frame would cost more than
    the fit."""
    flat = np.asarray(points).reshape(-1, 3)
    step = max(1, len(flat) // sample)
    try:
        check_plane_support(flat[::step], plane, config.threshold_m, config.crop)
    except PlaneNotFound:
        if step == 1:
            raise
        check_plane_support(flat, plane, config.threshold_m, config.crop)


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
        """Fresh filter and controller (a new run), built by name from :data:`FILTERS` and :data:`CONTROLLERS`."""
        c = self.config
        self._last_s: float | None = None
        self._phase: MissionPhase | None = None
        self.filter: RowFilter | None = FILTERS.create(c.filter, c)
        self.controller: RowController = CONTROLLERS.create(c.controller, c)
        self.frame_monitor = FrameMonitor()  # live streams only (process_cloud's received_s)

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
            if plane.inliers >= self.config.min_inliers:  # a degenerate cloud (a line) fits any plane through it
                _check_support(points, plane, self.config.plane)
        except (InvalidCloud, PlaneNotFound) as exc:
            return None, None, f"{type(exc).__name__}: {exc}"
        wall, error = self._wall(plane, stamp_s)
        min_cov = self.config.min_coverage
        if min_cov is not None and self.controller.entering:
            entry = self.config.entry_min_coverage
            min_cov = min_cov if entry is None else min(min_cov, entry)
        if wall is not None and min_cov is not None:
            coverage = plane_coverage(points, plane, self.config.plane.crop, self._quality)
            self.last_coverage = coverage
            if coverage < min_cov:
                return plane, None, f"partial plane: inliers cover {coverage:.2f} of the view < {min_cov:g}"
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
        received_s: float | None = None,
    ) -> FrameResult:
        """A camera frame ``(H, W, 3)`` or ``(N, 3)`` in the camera optical frame -> command.

        ``pose`` (odometry, base_link in odom) is needed by the mission controller, used by the tracking one.
        ``obstacle_ahead_m``: free distance ahead from a forward sensor, if any (the side
        camera cannot see the robot's path); closer than the safety limit stops the robot.
        ``received_s``: when a live frame arrived (the robot's clock); it turns on the stream checks of
        :attr:`frame_monitor` (late, frozen, clock jumps), and a faulty frame stops the robot without reaching
        the filter or the controller.  None (replay, tests): no stream checks.
        """
        if received_s is not None:
            fault = self.frame_monitor.check(points, stamp_s, received_s)
            if fault is not None:
                return FrameResult(stamp_s, None, None, None, STOP_COMMAND, Decision.STOP, fault[0], fault[0],
                                   cause=fault[1])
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
        usable = wall
        safety = self.controller.safety
        if wall is not None and safety is not None:
            reason, _ = wall_danger(wall, safety)
            if reason:
                usable = None  # the filter never sees absurd or dangerous walls; the controller does
                error = reason
        if self.filter is not None and self._phase in (MissionPhase.TURN, MissionPhase.ENTER):
            # no filter memory across a headland: while turning or entering, the estimate is the raw plane
            # (the planes seen in a turn are row ends and posts; their history would corrupt the next row)
            self.filter.reset()
        # the odometry pose, when given, makes the robot's own motion a known input of the CV filter's prediction
        estimate = self.filter.update(usable, stamp_s, odom=pose) if self.filter is not None else None
        out = self.controller.step(ControlInputs(estimate, wall, stamp_s, obstacle_ahead_m, pose))
        self._phase = out.phase
        if out.reset_filter:
            self.reset_filter()
        return FrameResult(
            stamp_s=stamp_s,
            plane=plane,
            wall=wall,
            estimate=estimate,
            command=out.command,
            decision=out.decision,
            reason=out.reason,
            error=error,
            row_side=out.row_side,
            phase=out.phase or "",
            cause=out.cause,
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
        regions = region_minima(ranges, c.max_range_m, faithful=c.faithful)
        return self.follower.step(ControlInputs(None, None, stamp_s, regions=regions))

    def tick(self, stamp_s: float) -> ControlOutput:
        return self.follower.step(ControlInputs(None, None, stamp_s))
