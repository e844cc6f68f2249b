"""Shared plumbing of the vinerow ROS 1 nodes: importing rospy, parameters, throttled logging."""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from typing import Any

from vinerow.errors import ConfigError, RosUnavailable


def import_rospy() -> Any:
    """``rospy``, or :class:`RosUnavailable` with the Debian packages to install."""
    try:
        import rospy
    except ImportError as exc:
        raise RosUnavailable(
            f"rospy is not importable ({exc}). On Debian 12: sudo apt-get install ros-core python3-rospy "
            "python3-std-msgs python3-sensor-msgs python3-geometry-msgs python3-nav-msgs python3-tf2-ros "
            "python3-rosbag (or scripts/install.sh --ros), and create the venv with --system-site-packages"
        ) from None
    return rospy


def init_node(name: str, argv: Sequence[str] | None) -> Any:
    """``rospy.init_node(name)`` with ROS remappings (``a:=b``, ``_param:=v``) taken from ``argv``."""
    rospy = import_rospy()
    args = [name, *(argv or [])]
    rospy.init_node(name, argv=args, anonymous=False)
    return rospy


def param(rospy: Any, name: str, default: Any) -> Any:
    """A private parameter ``~name`` (the thesis value as ``default``)."""
    value = rospy.get_param("~" + name, default)
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if default is not None and not isinstance(value, type(default)) and not (
        isinstance(default, (list, tuple)) and isinstance(value, (list, tuple))
    ):
        raise ConfigError(f"parameter ~{name} must be a {type(default).__name__}, got {value!r}")
    return value


class Throttle:
    """Log at most once per ``period_s`` for each key (a bad input stream must not flood /rosout)."""

    def __init__(self, log: Callable[[str], None], period_s: float = 2.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._log, self._period, self._clock = log, period_s, clock
        self._last: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}

    def __call__(self, key: str, text: str) -> None:
        now = self._clock()
        if now - self._last.get(key, -1e18) >= self._period:
            extra = self._suppressed.pop(key, 0)
            self._log(text + (f" ({extra} more like it not shown)" if extra else ""))
            self._last[key] = now
        else:
            self._suppressed[key] = self._suppressed.get(key, 0) + 1


def json_string(rospy: Any, obj: Any) -> Any:
    from std_msgs.msg import String

    return String(data=json.dumps(obj, allow_nan=False, default=float))


class RosNode:
    """Base of the node classes: the ``rospy`` module they run in and a throttled warning log."""

    def __init__(self, rospy: Any) -> None:
        self.rospy = rospy
        self.warn = Throttle(rospy.logwarn)


def spin(name: str, node: Callable[[Any], RosNode], argv: Sequence[str] | None) -> int:
    """Start ROS node ``name`` (remappings from ``argv``), build ``node(rospy)`` and spin until shutdown."""
    rospy = init_node(name, argv)
    node(rospy)
    rospy.spin()
    return 0
