"""vinerow.control: from the filtered wall to a velocity command: the thesis controller (B.4), the
tracking controller, the whole-block mission (row ends, headland turns), safety checks and the laser
wall follower (B.1).

Controllers get only sensors, odometry and a plan (no simulator truth) and
return :class:`ControlOutput`.  Lazy imports.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vinerow import lazy_exports

if TYPE_CHECKING:
    from vinerow.control.interface import ControlInputs, ControlOutput, RowController
    from vinerow.control.rows import (
        MapAnchoring,
        Mission,
        MissionConfig,
        PathFollower,
        RowEnd,
        RowEndConfig,
        RowEndDetector,
        RowSide,
        TurnConfig,
        dubins_path,
        pure_pursuit,
    )
    from vinerow.control.safety import SafetyConfig, Watchdog
    from vinerow.control.thesis import ThesisController, ThesisControllerConfig
    from vinerow.control.tracking import TrackingConfig, TrackingController
    from vinerow.control.wallfollow import WallFollower, WallFollowerConfig

_EXPORTS = {
    "ControlInputs": "vinerow.control.interface",
    "ControlOutput": "vinerow.control.interface",
    "MapAnchoring": "vinerow.control.rows",
    "RowController": "vinerow.control.interface",
    "ThesisController": "vinerow.control.thesis",
    "ThesisControllerConfig": "vinerow.control.thesis",
    "TrackingConfig": "vinerow.control.tracking",
    "TrackingController": "vinerow.control.tracking",
    "Mission": "vinerow.control.rows",
    "MissionConfig": "vinerow.control.rows",
    "PathFollower": "vinerow.control.rows",
    "RowEnd": "vinerow.control.rows",
    "RowEndConfig": "vinerow.control.rows",
    "RowEndDetector": "vinerow.control.rows",
    "RowSide": "vinerow.control.rows",
    "TurnConfig": "vinerow.control.rows",
    "dubins_path": "vinerow.control.rows",
    "pure_pursuit": "vinerow.control.rows",
    "SafetyConfig": "vinerow.control.safety",
    "Watchdog": "vinerow.control.safety",
    "WallFollower": "vinerow.control.wallfollow",
    "WallFollowerConfig": "vinerow.control.wallfollow",
}
__all__ = [
    "ControlInputs",
    "ControlOutput",
    "MapAnchoring",
    "Mission",
    "MissionConfig",
    "PathFollower",
    "RowController",
    "RowEnd",
    "RowEndConfig",
    "RowEndDetector",
    "RowSide",
    "SafetyConfig",
    "ThesisController",
    "ThesisControllerConfig",
    "TrackingConfig",
    "TrackingController",
    "TurnConfig",
    "WallFollower",
    "WallFollowerConfig",
    "Watchdog",
    "dubins_path",
    "pure_pursuit",
]
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
