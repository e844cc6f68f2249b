"""ROS 1 message classes shipped with vinerow, and conversions to and from vinerow records.

The wall message (``msg/Wall.msg``, the thesis's ``motion_controller/wall``)
and the robot's I/O message (``msg/robo_io.msg``, ``robo_explorer/robo_io``)
are ``.msg`` files in this package.  No catkin build is needed: the classes
are generated at import time by ``genpy.dynamic.generate_dynamic`` (the
machinery ``rosbag`` uses for messages it has no package for) from the
``.msg`` text plus the std_msgs/Header definition of the installed
``std_msgs``, so their md5sums are exactly what ``genmsg`` would compute.

Every converter here is a pure function of its message; the nodes only call
them.  Bad messages raise :class:`~vinerow.errors.InputError` subclasses.
"""

from __future__ import annotations

import math
from functools import cache
from importlib import resources
from typing import Any

import numpy as np

from vinerow.errors import InputError, InvalidCloud, RosUnavailable
from vinerow.io.pointcloud import Float32Array, decode_pointcloud2, encode_xyz
from vinerow.records import FloatArray, Plane, VelocityCommand, WallMeasurement

WALL_TYPE = "vinerow/Wall"
ROBO_IO_TYPE = "robo_explorer/robo_io"


def msg_text(name: str) -> str:
    """The text of a shipped ``.msg`` file (``"Wall"``, ``"robo_io"``)."""
    return (resources.files("vinerow.ros") / "msg" / f"{name}.msg").read_text()


@cache
def _generated() -> dict[str, Any]:
    try:
        import genpy.dynamic
        import std_msgs.msg
    except ImportError as exc:
        raise RosUnavailable(f"ROS 1 Python packages are missing ({exc}); install python3-genpy python3-std-msgs") \
            from None
    header = "\n" + "=" * 80 + "\nMSG: std_msgs/Header\n" + std_msgs.msg.Header._full_text
    out: dict[str, Any] = {}
    out.update(genpy.dynamic.generate_dynamic(WALL_TYPE, msg_text("Wall") + header))
    out.update(genpy.dynamic.generate_dynamic(ROBO_IO_TYPE, msg_text("robo_io")))
    return out


def wall_class() -> Any:
    """The genpy class of ``vinerow/Wall``."""
    return _generated()[WALL_TYPE]


def robo_io_class() -> Any:
    """The genpy class of ``robo_explorer/robo_io``."""
    return _generated()[ROBO_IO_TYPE]


# --- stamps ---------------------------------------------------------------------


def stamp_to_s(stamp: Any) -> float:
    """A rospy/genpy Time (secs, nsecs) as float seconds."""
    return float(stamp.secs) + 1e-9 * float(stamp.nsecs)


def s_to_stamp(t_s: float) -> Any:
    import rospy

    return rospy.Time.from_sec(max(0.0, float(t_s)))


# --- point clouds ------------------------------------------------------------------


def points_from_cloud(msg: Any) -> Float32Array:
    """Decode a sensor_msgs/PointCloud2 into float32 (H, W, 3) or (N, 3); raises InvalidCloud."""
    pts = decode_pointcloud2(msg, organized=True)
    if pts.size == 0:
        raise InvalidCloud("empty PointCloud2")
    return pts


def cloud_from_points(points: Any, stamp: Any, frame_id: str) -> Any:
    """A sensor_msgs/PointCloud2 (float32 x, y, z) of ``(N, 3)`` or ``(H, W, 3)`` points."""
    from sensor_msgs.msg import PointCloud2, PointField
    from std_msgs.msg import Header

    enc = encode_xyz(points)
    msg = PointCloud2()
    msg.header = Header(stamp=stamp, frame_id=frame_id)
    msg.height, msg.width = enc.height, enc.width
    msg.fields = [PointField(name=f.name, offset=f.offset, datatype=f.datatype, count=f.count) for f in enc.fields]
    msg.is_bigendian = enc.is_bigendian
    msg.point_step, msg.row_step = enc.point_step, enc.row_step
    msg.data = enc.data
    msg.is_dense = enc.is_dense
    return msg


# --- wall ------------------------------------------------------------------------


def wall_msg_from_plane(plane: Plane, stamp: Any, frame_id: str) -> Any:
    """The wall message of a plane, in vinerow's convention: ``normal_vector`` towards the camera, ``distance`` > 0.

    ``normal_vector . p + distance = 0`` in ``frame_id``: the same numbers as
    :class:`~vinerow.records.Plane` and ``vinerow plane --json`` (msg/Wall.msg).
    """
    msg = wall_class()()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.distance = float(plane.offset_m)
    msg.normal_vector = [float(v) for v in np.asarray(plane.normal, dtype=np.float64)]
    return msg


def plane_from_wall_msg(msg: Any) -> Plane:
    """The vinerow :class:`Plane` (normal towards the camera) of a wall message; raises InputError.

    A normal with a positive optical z component is the thesis's PCL
    orientation (away from the camera, in bags recorded by the thesis node or
    before vinerow adopted one convention): a camera that sees the wall has it
    in front, so the normal towards the camera has a negative z.  That
    normal is flipped, the distance is the same in both.
    """
    try:
        n = np.asarray(list(msg.normal_vector), dtype=np.float64)
        d = float(msg.distance)
    except (AttributeError, TypeError, ValueError) as exc:
        raise InputError(f"malformed wall message: {exc}") from None
    if n.shape != (3,):
        raise InputError(f"wall message normal_vector must have 3 values, got {n.size}")
    norm = float(np.linalg.norm(n))
    if not (np.all(np.isfinite(n)) and math.isfinite(d)) or abs(norm - 1.0) > 0.05:
        raise InputError(f"wall message normal must be a finite unit vector and distance finite (|n| = {norm:.3f})")
    towards = n / norm if n[2] <= 0.0 else -n / norm
    return Plane(normal=towards, offset_m=d, inliers=0, points=0, rms_m=0.0)


def no_wall_msg(stamp: Any, frame_id: str) -> Any:
    """The wall message of a frame that gave no usable wall: no ``normal_vector`` values, ``distance`` NaN.

    The plane node publishes one for every cloud whose plane the pipeline rejected (or that had none), so
    the motion node steps its filter and controller on every camera frame, as ``RowPipeline`` does.
    """
    msg = wall_class()()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.distance = math.nan
    msg.normal_vector = []
    return msg


def is_no_wall(msg: Any) -> bool:
    """True for :func:`no_wall_msg`'s messages (an empty ``normal_vector``)."""
    try:
        return len(msg.normal_vector) == 0
    except TypeError:
        return False


def polygon_points(wall: WallMeasurement, half_size_m: float = 1.0) -> list[tuple[float, float, float]]:
    """The thesis RViz marker (B.4 lines 86-96): four points around the wall point, along and across the wall."""
    p = np.asarray(wall.point_base, dtype=np.float64)
    n = np.asarray(wall.normal_base, dtype=np.float64)
    u = np.array([-n[1], n[0], 0.0])
    nu = float(np.linalg.norm(u))
    u = u / nu if nu > 1e-9 else np.array([1.0, 0.0, 0.0])
    v = np.cross(n, u)
    v = v / max(float(np.linalg.norm(v)), 1e-12)
    u, v = u * half_size_m, v * half_size_m
    return [tuple(map(float, q)) for q in (p - u, p - v, p + u, p + v)]  # type: ignore[misc]


def desired_line_points(wall: WallMeasurement, distance_m: float,
                        half_length_m: float = 1.0) -> list[tuple[float, float, float]]:
    """Two points (base_link, z = 0) of the line ``distance_m`` from the wall, parallel to it: where the
    controller wants base_link to be (the wall's horizontal normal points away from the robot)."""
    n = np.asarray(wall.normal_base, dtype=np.float64)
    p = np.asarray(wall.point_base, dtype=np.float64)
    h = np.array([n[0], n[1], 0.0])
    nh = float(np.linalg.norm(h))
    h = h / nh if nh > 1e-9 else np.array([0.0, -1.0, 0.0])
    along = np.array([-h[1], h[0], 0.0])
    centre = np.array([p[0], p[1], 0.0]) - h * float(distance_m)
    centre = centre - along * float(np.dot(centre, along))  # abreast of base_link
    return [tuple(map(float, q)) for q in (centre - along * half_length_m, centre + along * half_length_m)]  # type: ignore[misc]


def _marker(stamp: Any, frame_id: str, ns: str, kind: int, rgba: tuple[float, float, float, float],
            points: list[tuple[float, float, float]], width_m: float, lifetime_s: float) -> Any:
    import genpy
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker  # type: ignore[import-untyped]

    m = Marker()
    m.header.stamp, m.header.frame_id = stamp, frame_id
    m.ns, m.id, m.type, m.action = ns, 0, kind, Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = width_m if kind == Marker.LINE_STRIP else 1.0
    m.scale.y = m.scale.z = 1.0 if kind != Marker.LINE_STRIP else 0.0
    m.color.r, m.color.g, m.color.b, m.color.a = rgba
    m.points = [Point(*q) for q in points]
    m.lifetime = genpy.Duration.from_sec(lifetime_s)
    return m


PLANE_NS = "vinerow_wall_plane"
LINE_NS = "vinerow_desired_line"


def wall_markers(wall: WallMeasurement | None, desired_distance_m: float, stamp: Any, frame_id: str,
                 half_size_m: float = 1.0, lifetime_s: float = 1.0) -> Any:
    """visualization_msgs/MarkerArray: the wall plane (a square, two triangles) and the desired line.

    Without a wall both markers are deleted (``DELETE``), so RViz and Foxglove show no stale plane.
    """
    from visualization_msgs.msg import Marker, MarkerArray  # type: ignore[import-untyped]

    out = MarkerArray()
    if wall is None:
        for ns in (PLANE_NS, LINE_NS):
            m = Marker()
            m.header.stamp, m.header.frame_id = stamp, frame_id
            m.ns, m.id, m.action = ns, 0, Marker.DELETE
            out.markers.append(m)
        return out
    a, b, c, d = polygon_points(wall, half_size_m)
    out.markers.append(_marker(stamp, frame_id, PLANE_NS, Marker.TRIANGLE_LIST, (0.1, 0.8, 0.2, 0.5),
                               [a, b, c, a, c, d], 0.0, lifetime_s))
    out.markers.append(_marker(stamp, frame_id, LINE_NS, Marker.LINE_STRIP, (0.2, 0.4, 1.0, 1.0),
                               desired_line_points(wall, desired_distance_m, half_size_m), 0.02, lifetime_s))
    return out


# --- diagnostics ------------------------------------------------------------------------

DIAG_OK, DIAG_WARN, DIAG_ERROR, DIAG_STALE = 0, 1, 2, 3  # diagnostic_msgs/DiagnosticStatus levels


def diagnostic_array(stamp: Any, name: str, level: int, message: str, values: dict[str, str],
                     hardware_id: str = "vinerow") -> Any:
    """diagnostic_msgs/DiagnosticArray with one status ``name`` (the node) and its key-values."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # type: ignore[import-untyped]

    st = DiagnosticStatus(level=int(level), name=name, message=message, hardware_id=hardware_id,
                          values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()])
    arr = DiagnosticArray()
    arr.header.stamp = stamp
    arr.status = [st]
    return arr


# --- velocity ---------------------------------------------------------------------


def twist_from_command(cmd: VelocityCommand) -> Any:
    from geometry_msgs.msg import Twist

    t = Twist()
    t.linear.x, t.linear.y, t.angular.z = float(cmd.vx_mps), float(cmd.vy_mps), float(cmd.wz_radps)
    return t


def command_from_twist(msg: Any) -> VelocityCommand:
    try:
        vals = (float(msg.linear.x), float(msg.linear.y), float(msg.angular.z))
    except (AttributeError, TypeError, ValueError) as exc:
        raise InputError(f"malformed Twist: {exc}") from None
    if not all(math.isfinite(v) for v in vals):
        raise InputError(f"Twist has non-finite values {vals}")
    return VelocityCommand(*vals)


# --- I/O board ----------------------------------------------------------------------


def robo_io_from_status(io: Any) -> Any:
    """robo_explorer/robo_io of the vehicle layer's IoStatus.

    ``out_0`` is the light: on when the light is switched on or while a bag
    is being recorded (so the operator sees that it records; the thesis
    blinked it once on start and twice on stop, B.5 lines 96-118).
    """
    msg = robo_io_class()()
    msg.out_0 = bool(getattr(io, "light", False)) or bool(getattr(io, "record", False))
    msg.out_1 = bool(getattr(io, "out_1", False))
    msg.out_2 = bool(getattr(io, "out_2", False))
    msg.out_3 = bool(getattr(io, "out_3", False))
    return msg


# --- joystick ------------------------------------------------------------------------


def joy_fields(msg: Any) -> tuple[float, tuple[float, ...], tuple[int, ...]]:
    """``(stamp_s, axes, buttons)`` of a sensor_msgs/Joy; raises InputError."""
    try:
        axes = tuple(float(a) for a in msg.axes)
        buttons = tuple(int(b) for b in msg.buttons)
        stamp_s = stamp_to_s(msg.header.stamp)
    except (AttributeError, TypeError, ValueError) as exc:
        raise InputError(f"malformed Joy: {exc}") from None
    if not all(math.isfinite(a) for a in axes):
        raise InputError("Joy axes must be finite")
    return stamp_s, axes, buttons


def joy_msg(stamp: Any, axes: Any, buttons: Any, frame_id: str = "") -> Any:
    from sensor_msgs.msg import Joy

    m = Joy()
    m.header.stamp = stamp
    m.header.frame_id = frame_id
    m.axes = [float(a) for a in axes]
    m.buttons = [int(b) for b in buttons]
    return m


# --- encoders -------------------------------------------------------------------------


def parse_enc_string(text: str) -> tuple[float, tuple[int, int, int, int], int]:
    """``"stamp, RL, RR, FR, FL, count"`` (B.6 line 22, /robo_explorer/enc) -> (stamp_s, ticks, count).

    Raises :class:`InputError` for anything else (wrong field count, non-numbers, non-integral ticks).
    """
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 6:
        raise InputError(f"encoder string needs 6 comma-separated fields (stamp, RL, RR, FR, FL, count), "
                         f"got {len(parts)}: {str(text)[:80]!r}")
    try:
        stamp = float(parts[0])
        nums = [float(p) for p in parts[1:]]
    except ValueError:
        raise InputError(f"encoder string has a non-number: {str(text)[:80]!r}") from None
    if not (math.isfinite(stamp) and all(math.isfinite(v) and v == int(v) for v in nums)):
        raise InputError(f"encoder string needs a finite stamp and whole tick counts: {str(text)[:80]!r}")
    t = [int(v) for v in nums]
    return stamp, (t[0], t[1], t[2], t[3]), t[4]


# --- odometry ------------------------------------------------------------------------


def yaw_quaternion(yaw_rad: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation about z."""
    return (0.0, 0.0, math.sin(yaw_rad / 2.0), math.cos(yaw_rad / 2.0))


def odometry_msg(stamp: Any, x_m: float, y_m: float, yaw_rad: float, vx_mps: float, vy_mps: float, wz_radps: float,
                 odom_frame: str, base_frame: str) -> Any:
    from nav_msgs.msg import Odometry

    o = Odometry()
    o.header.stamp = stamp
    o.header.frame_id = odom_frame
    o.child_frame_id = base_frame
    o.pose.pose.position.x, o.pose.pose.position.y = float(x_m), float(y_m)
    q = yaw_quaternion(yaw_rad)
    o.pose.pose.orientation.x, o.pose.pose.orientation.y, o.pose.pose.orientation.z, o.pose.pose.orientation.w = q
    o.twist.twist.linear.x, o.twist.twist.linear.y = float(vx_mps), float(vy_mps)
    o.twist.twist.angular.z = float(wz_radps)
    return o


def transform_msg(stamp: Any, parent: str, child: str, translation: Any, quaternion_xyzw: Any) -> Any:
    from geometry_msgs.msg import TransformStamped

    t = TransformStamped()
    t.header.stamp = stamp
    t.header.frame_id = parent
    t.child_frame_id = child
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = (float(v) for v in translation)
    r = t.transform.rotation
    r.x, r.y, r.z, r.w = (float(v) for v in quaternion_xyzw)
    return t


def transform_from_msg(msg: Any) -> tuple[FloatArray, FloatArray]:
    """``(translation, quaternion_xyzw)`` of a geometry_msgs/TransformStamped."""
    tr, r = msg.transform.translation, msg.transform.rotation
    return np.array([tr.x, tr.y, tr.z], dtype=np.float64), np.array([r.x, r.y, r.z, r.w], dtype=np.float64)
