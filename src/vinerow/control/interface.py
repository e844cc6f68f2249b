"""The one interface of every vinerow controller: ``step(ControlInputs) -> ControlOutput``.

The pipeline, the simulator and the ROS motion node call every controller
alike (:class:`RowController`); which one runs is a name in
``vinerow.pipeline.CONTROLLERS`` (docs/architecture.md, "Seams").  A
controller takes what it needs from one :class:`ControlInputs` record and
ignores the rest (the thesis controller ignores the pose; the laser wall
follower reads only ``regions``), and says everything it decided in one
:class:`ControlOutput`: the command, the action, why, the structured cause
of a stop, and, for the whole-block mission, the row side, its phase and
whether the filter must forget the last side.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from vinerow.control.safety import SafetyConfig
from vinerow.records import (
    Decision,
    MissionPhase,
    Pose2D,
    RowEstimate,
    StopCause,
    VelocityCommand,
    WallMeasurement,
)


class Regions(Protocol):
    """The five laser region minima (``perception.laser.LaserRegions`` is one; control may not import perception)."""

    @property
    def right(self) -> float: ...
    @property
    def fright(self) -> float: ...
    @property
    def front(self) -> float: ...
    @property
    def fleft(self) -> float: ...
    @property
    def left(self) -> float: ...


@dataclass(frozen=True)
class ControlInputs:
    """Everything a controller may use at one step (no ground truth: sensors, odometry and the stamp).

    ``estimate``: the filter's output (None without a filter); ``wall``: the
    raw measurement of this frame (None: no plane); ``stamp_s``: the frame's
    time; ``obstacle_ahead_m``: free distance ahead from a forward sensor
    (None: no such sensor); ``pose``: base_link in the odometry frame (None:
    no odometry; the mission needs it); ``regions``: laser region minima
    (the laser wall follower's input; None: no new scan).
    """

    estimate: RowEstimate | None
    wall: WallMeasurement | None
    stamp_s: float
    obstacle_ahead_m: float | None = None
    pose: Pose2D | None = None
    regions: Regions | None = None


@dataclass(frozen=True)
class ControlOutput:
    """A velocity command, the action it belongs to, and a human-readable reason.

    ``reason`` always says why the controller did what it did (which branch of
    the thesis tree, or why it slowed or stopped), so reports can show it.
    ``cause`` classifies a stop (``Decision.STOP``; None otherwise), so
    metrics never parse ``reason``.  The mission also fills ``row_side``
    (index of the side followed or turned into; None when done), ``phase``
    and ``reset_filter`` (the caller should reset its filter: a new side
    begins); other controllers leave them at their defaults.
    """

    command: VelocityCommand
    decision: Decision
    reason: str
    cause: StopCause | None = None
    row_side: int | None = None
    phase: MissionPhase | None = None
    reset_filter: bool = False


class RowController(Protocol):
    """What the pipeline needs of a controller (``pipeline.CONTROLLERS`` builds them by name)."""

    def step(self, inputs: ControlInputs) -> ControlOutput:
        """One control step."""
        ...

    def reset(self) -> None:
        """Forget the run: a fresh controller."""
        ...

    @property
    def safety(self) -> SafetyConfig | None:
        """The limits the pipeline screens raw walls with before the filter (None: no camera walls)."""
        ...

    @property
    def entering(self) -> bool:
        """True while the controller enters a row side and accepts planes covering part of the view."""
        ...
