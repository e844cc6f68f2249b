"""Shared plumbing of the vinerow ROS 1 nodes: importing rospy, parameters, throttled logging, diagnostics."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from vinerow.checks import check_choice, check_finite, check_integer, check_positive
from vinerow.config import CameraMount
from vinerow.errors import ConfigError, InputError, RosUnavailable, VinerowError


def import_rospy() -> Any:
    """``rospy``, or :class:`RosUnavailable` with the Debian packages to install."""
    try:
        import rospy
    except ImportError as exc:
        raise RosUnavailable(
            f"rospy is not importable ({exc}). On Debian 12: sudo apt-get install ros-core python3-rospy "
            "python3-std-msgs python3-sensor-msgs python3-geometry-msgs python3-nav-msgs python3-tf2-ros "
            "python3-rosbag python3-diagnostic-msgs python3-visualization-msgs (or scripts/install.sh --ros), "
            "and create the venv with --system-site-packages"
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


Check = Callable[[Any, str], Any]


@dataclass(frozen=True)
class Param:
    """One private parameter ``~name`` of a node: its default (the thesis value) and its check.

    ``check(value, "~name")`` returns the value to use (converted) or raises
    :class:`~vinerow.errors.ConfigError` naming the parameter (a ``vinerow.checks`` function).
    """

    name: str
    default: Any
    check: Check
    doc: str = ""


def as_bool(value: Any, name: str) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{name} must be true or false, got {value!r}")
    return value


def as_str(value: Any, name: str) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"{name} must be a string, got {value!r}")
    return value


def as_positive(value: Any, name: str) -> float:
    return check_positive(value, name)


def as_seed(value: Any, name: str) -> int:
    return check_integer(value, name, minimum=0)


def as_choice(choices: Sequence[str]) -> Check:
    def check(value: Any, name: str) -> str:
        return check_choice(as_str(value, name), name, tuple(choices))

    return check


def as_interval(value: Any, name: str) -> tuple[float, float]:
    """Two finite numbers ``[low, high]`` with ``low < high``."""
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ConfigError(f"{name} must be a list of two numbers [low, high], got {value!r}")
    low, high = (check_finite(v, f"{name}[{i}]") for i, v in enumerate(value))
    if not low < high:
        raise ConfigError(f"{name} must be [low, high] with low < high, got {value!r}")
    return low, high


def read_params(rospy: Any, params: Sequence[Param]) -> dict[str, Any]:
    """Every ``~name`` of ``params``, checked; the values in use are written back (``rosparam get`` shows them).

    Raises :class:`ConfigError` for the first bad value (the node then refuses to start, :func:`spin`).
    """
    values: dict[str, Any] = {}
    for p in params:
        raw = rospy.get_param("~" + p.name, p.default)
        values[p.name] = p.check(raw, "~" + p.name)
    for name, value in values.items():
        rospy.set_param("~" + name, list(value) if isinstance(value, tuple) else value)
    return values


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


def diagnostics_publisher(rospy: Any) -> Any:
    """The ``/diagnostics`` publisher (diagnostic_msgs/DiagnosticArray), or RosUnavailable naming the package."""
    try:
        from diagnostic_msgs.msg import DiagnosticArray  # type: ignore[import-untyped]
    except ImportError as exc:
        raise RosUnavailable(f"diagnostic_msgs is not importable ({exc}); apt-get install python3-diagnostic-msgs") \
            from None
    from vinerow.ros.topics import DIAGNOSTICS

    return rospy.Publisher(DIAGNOSTICS, DiagnosticArray, queue_size=10)


EXIT_BAD_PARAMETER = 2  # as the command line's exit status for bad input (vinerow.cli.EXIT_BAD_INPUT)


def spin(name: str, node: Callable[[Any], Any], argv: Sequence[str] | None) -> int:
    """Start ROS node ``name`` (remappings from ``argv``), build ``node(rospy)`` and spin until shutdown.

    A node that cannot start (a bad parameter, a missing message package) logs one fatal line and
    returns :data:`EXIT_BAD_PARAMETER` without spinning.
    """
    rospy = init_node(name, argv)
    try:
        set_priority(rospy)
        node(rospy)
    except VinerowError as exc:
        rospy.logfatal(f"{rospy.get_name()} not started: {exc}")
        rospy.signal_shutdown("bad parameter")
        return EXIT_BAD_PARAMETER
    rospy.spin()
    return 0


NICE_RANGE = (-20, 19)  # Linux nice values; lower runs first


def set_priority(rospy: Any) -> int:
    """Apply the node's ``~nice`` parameter (0: unchanged) before it starts its threads, which inherit it.

    A robot's row follower should run ahead of background work (logging, compression, a user's scripts): with
    two busy processes on a 2-core machine, ``_nice:=-10`` keeps the decision latency p99 under 50 ms where the
    default priority does not (docs/ros.md "Latency"). Lowering the value needs root or CAP_SYS_NICE; without
    it the node warns and runs at the default priority.
    """
    value = check_integer(param(rospy, "nice", 0), "~nice", minimum=NICE_RANGE[0], maximum=NICE_RANGE[1],
                          error=ConfigError)
    if value != 0:
        try:
            os.setpriority(os.PRIO_PROCESS, 0, value)
        except OSError as exc:
            rospy.logwarn(f"{rospy.get_name()}: ~nice {value} not applied ({exc.strerror}; needs CAP_SYS_NICE), "
                          "running at the default priority")
    return value


LATENCY_WARN_MS = 50.0  # the decision latency bound of issue 15: a p99 above it is a WARN


def stats_level(summary: Mapping[str, Any], reported: int, what: str) -> tuple[int, str] | None:
    """(level, message) of a FrameStats summary: STALE when no frame came since ``reported`` frames,
    WARN when the latency p99 is over :data:`LATENCY_WARN_MS`; None when neither (the node says)."""
    from vinerow.ros.messages import DIAG_STALE, DIAG_WARN

    if summary["frames"] + summary["errors"] == reported:
        return DIAG_STALE, f"no {what}"
    if summary["latency_ms_p99"] > LATENCY_WARN_MS:
        return DIAG_WARN, f"latency p99 {summary['latency_ms_p99']:.0f} ms"
    return None


def summary_values(summary: Mapping[str, Any]) -> dict[str, str]:
    """Diagnostic key-values of a stats summary: numbers with 3 decimals, dicts as JSON."""
    out: dict[str, str] = {}
    for k, v in summary.items():
        if isinstance(v, float):
            out[k] = f"{v:.3f}"
        elif isinstance(v, dict):
            out[k] = json.dumps(v, sort_keys=True)
        else:
            out[k] = str(v)
    return out


class MountLookup:
    """Camera frame -> :class:`~vinerow.config.CameraMount` (``base_frame`` <- camera) from tf2.

    Cached per frame id: the mount is static (robot_state_publisher sends it on ``/tf_static``).
    A frame not (yet) in tf raises :class:`~vinerow.errors.InputError`.
    """

    def __init__(self, rospy: Any, base_frame: str, timeout_s: float = 0.05) -> None:
        import tf2_ros

        self.rospy, self.base_frame, self.timeout_s = rospy, base_frame, timeout_s
        self.buffer = tf2_ros.Buffer()
        self.listener = tf2_ros.TransformListener(self.buffer)
        self._cache: dict[str, CameraMount] = {}

    def __call__(self, frame_id: str) -> CameraMount:
        import tf2_ros

        if frame_id not in self._cache:
            try:
                msg = self.buffer.lookup_transform(self.base_frame, frame_id, self.rospy.Time(0),
                                                   self.rospy.Duration(self.timeout_s))
            except tf2_ros.TransformException as exc:
                raise InputError(f"no transform {frame_id} -> {self.base_frame} in tf yet ({exc})") from None
            tr, r = msg.transform.translation, msg.transform.rotation
            self._cache[frame_id] = CameraMount(translation_m=(float(tr.x), float(tr.y), float(tr.z)),
                                                quaternion_xyzw=(float(r.x), float(r.y), float(r.z), float(r.w)),
                                                camera_frame=frame_id, base_frame=self.base_frame)
        return self._cache[frame_id]
