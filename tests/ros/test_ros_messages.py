"""Shipped ROS 1 messages (md5 as genmsg computes it), conversions and node helpers, without a roscore."""

from __future__ import annotations

import hashlib
import io
import math
import sys

import numpy as np
import pytest

pytest.importorskip("rospy", reason="the ROS message tests need rospy (Debian python3-rospy, scripts/install.sh --ros)")

from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.config import CameraMount
from vinerow.errors import InputError, InvalidCloud, RosUnavailable
from vinerow.geometry import Transform, wall_from_plane
from vinerow.records import Plane, VelocityCommand
from vinerow.ros import messages as m
from vinerow.ros.stats import FrameStats

HEADER_MD5 = "2176decaecbce78abc3b96ef049fabed"  # std_msgs/Header, ROS 1


def test_wall_md5_is_what_genmsg_computes_and_the_wire_format_round_trips() -> None:
    wall = m.wall_class()
    # genmsg: the md5 of the definition with comments dropped and Header replaced by its md5
    text = f"{HEADER_MD5} header\nfloat64 distance\nfloat64[] normal_vector"
    assert wall._md5sum == hashlib.md5(text.encode()).hexdigest()
    assert wall._type == "vinerow/Wall"
    msg = wall(distance=0.5, normal_vector=[0.0, 0.6, 0.8])
    msg.header.frame_id = "cam"
    buf = io.BytesIO()
    msg.serialize(buf)
    back = wall().deserialize(buf.getvalue())
    assert back.distance == 0.5
    assert list(back.normal_vector) == [0.0, 0.6, 0.8]
    assert back.header.frame_id == "cam"
    robo = m.robo_io_class()
    assert robo._md5sum == hashlib.md5(b"bool out_0\nbool out_1\nbool out_2\nbool out_3").hexdigest()
    assert robo._type == "robo_explorer/robo_io"


@settings(max_examples=60, derandomize=True, deadline=None)
@given(st.floats(-0.5, 0.5), st.floats(-0.3, 0.3), st.floats(0.1, 3.0))
def test_plane_wall_message_round_trip(a: float, b: float, d: float) -> None:
    n = np.array([a, b, -1.0])
    n /= np.linalg.norm(n)
    plane = Plane(n, d, 10, 12, 0.0)
    import rospy

    msg = m.wall_msg_from_plane(plane, rospy.Time(5, 0), "cam")
    np.testing.assert_allclose(msg.normal_vector, n)  # towards the camera, as Plane and vinerow plane --json
    assert msg.distance == d
    back = m.plane_from_wall_msg(msg)
    np.testing.assert_allclose(back.normal, n, atol=1e-12)
    assert back.offset_m == d
    msg.normal_vector = list(-n)  # the thesis node's PCL orientation (B.3: distance = -d), as in older bags
    legacy = m.plane_from_wall_msg(msg)
    np.testing.assert_allclose(legacy.normal, n, atol=1e-12)
    assert legacy.offset_m == d


@pytest.mark.parametrize("normal", [[1.0, 0.0], [0.0, 0.0, 2.0], [math.nan, 0.0, 1.0], [0.0, 0.0, 1.0, 0.0]])
def test_bad_wall_messages_raise(normal: list[float]) -> None:
    msg = m.wall_class()(distance=0.5, normal_vector=normal)
    with pytest.raises(InputError):
        m.plane_from_wall_msg(msg)
    with pytest.raises(InputError):
        m.plane_from_wall_msg(object())


def test_polygon_is_centred_on_the_wall_point_and_lies_in_the_wall() -> None:
    plane = Plane(np.array([0.0, 0.0, -1.0]), 0.31, 10, 10, 0.0)
    wall = wall_from_plane(plane, Transform.from_mount(CameraMount()), 1.0)
    pts = np.array(m.polygon_points(wall, 0.5))
    np.testing.assert_allclose(pts.mean(axis=0), wall.point_base, atol=1e-12)
    np.testing.assert_allclose((pts - wall.point_base) @ wall.normal_base, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(pts - wall.point_base, axis=1), 0.5)


def test_encoder_string_parsing() -> None:
    assert m.parse_enc_string("12.5, 1, -2, 3, 4.0, 7") == (12.5, (1, -2, 3, 4), 7)
    for bad in ("", "hello", "1, 2, 3", "1, 2, 3, 4, 5, 6, 7", "x, 1, 2, 3, 4, 5", "1, 2.5, 3, 4, 5, 6",
                "nan, 1, 2, 3, 4, 5", "1, inf, 2, 3, 4, 5"):
        with pytest.raises(InputError):
            m.parse_enc_string(bad)


def test_twist_joy_cloud_conversions() -> None:
    import rospy
    from sensor_msgs.msg import Joy

    t = m.twist_from_command(VelocityCommand(0.2, -0.1, 0.3))
    assert m.command_from_twist(t) == VelocityCommand(0.2, -0.1, 0.3)
    t.angular.z = math.inf
    with pytest.raises(InputError):
        m.command_from_twist(t)
    j = m.joy_msg(rospy.Time(3, 500000000), [0.5, -1.0], [1, 0, 1])
    assert m.joy_fields(j) == (3.5, (0.5, -1.0), (1, 0, 1))
    bad = Joy()
    bad.axes = [math.nan]
    with pytest.raises(InputError):
        m.joy_fields(bad)
    pts = np.random.default_rng(0).normal(size=(4, 5, 3)).astype(np.float32)
    cloud = m.cloud_from_points(pts, rospy.Time(1, 0), "cam")
    np.testing.assert_array_equal(m.points_from_cloud(cloud), pts)
    with pytest.raises(InvalidCloud, match="empty"):
        m.points_from_cloud(m.cloud_from_points(np.zeros((0, 3)), rospy.Time(1, 0), "cam"))


def test_robo_io_light_shows_recording() -> None:
    from vinerow.vehicle.modes import IoStatus

    assert m.robo_io_from_status(IoStatus(record=True)).out_0
    assert m.robo_io_from_status(IoStatus(light=True)).out_0
    io_msg = m.robo_io_from_status(IoStatus(out_1=True, out_3=True))
    assert (io_msg.out_0, io_msg.out_1, io_msg.out_2, io_msg.out_3) == (False, True, False, True)


def test_odometry_message_and_yaw_quaternion() -> None:
    import rospy

    o = m.odometry_msg(rospy.Time(1, 0), 1.0, 2.0, math.pi / 2, 0.1, 0.0, 0.2, "odom", "base_link")
    q = o.pose.pose.orientation
    assert (q.x, q.y, q.z, q.w) == pytest.approx((0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)))
    assert (o.header.frame_id, o.child_frame_id) == ("odom", "base_link")


def test_frame_stats_percentiles_drops_and_trend() -> None:
    s = FrameStats(window=100)
    for i in range(100):
        s.add(0.001 * (i % 10 + 1), 0.01, seq=2 * i)  # every other frame dropped by the queue
    s.error("InvalidCloud: x", seq=200)
    out = s.summary()
    assert out["frames"] == 100
    assert out["errors"] == 1
    assert out["dropped"] == 100
    assert out["process_ms_max"] == pytest.approx(10.0)
    assert out["latency_ms_trend"] == pytest.approx(0.0)
    growing = FrameStats(window=50)
    for i in range(50):
        growing.add(0.001, 0.01 * i)
    assert growing.summary()["latency_ms_trend"] > 100


def test_missing_rospy_is_a_clear_error(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from vinerow.cli import main
    from vinerow.ros._node import import_rospy

    monkeypatch.setitem(sys.modules, "rospy", None)
    with pytest.raises(RosUnavailable, match="apt-get install ros-core python3-rospy"):
        import_rospy()
    assert main(["ros", "plane"]) == 2
    assert "vinerow ros: error: rospy is not importable" in capsys.readouterr().err


def test_sim_bridge_inverts_the_arbiter_output_mapping() -> None:
    from vinerow.config import RobotGeometry
    from vinerow.records import SteeringMode
    from vinerow.ros.sim_node import drive_from_robot_cmd, mode_from_outputs, scripted_joy
    from vinerow.vehicle.arbiter import ArbiterConfig
    from vinerow.vehicle.kinematics import steer_limit_rad
    from vinerow.vehicle.modes import mode_levels
    from vinerow.vehicle.teleop import Handshake, JoyState, decode

    for mode in SteeringMode:
        assert mode_from_outputs(*mode_levels(mode)) is mode
    cfg, limit = ArbiterConfig(), steer_limit_rad(RobotGeometry())
    d = drive_from_robot_cmd(0.3 / cfg.max_speed_mps * cfg.max_pwm, 0.5, SteeringMode.TWO_WD, cfg, limit)
    assert (d.speed_mps, d.steer_rad) == pytest.approx((0.3, 0.5 * limit))
    assert drive_from_robot_cmd(60.0, -1.0, SteeringMode.SIDE, cfg, limit).steer_rad == 0.0
    assert drive_from_robot_cmd(1e6, 0.0, SteeringMode.TWO_WD, cfg, limit).speed_mps == cfg.max_speed_mps
    # the scripted pad's handshake arms the vehicle layer's handshake
    hs = Handshake()
    for t in np.arange(0.0, 3.5, 0.05):
        axes, buttons = scripted_joy(float(t))
        hs.feed(decode(JoyState(float(t), axes, buttons)))
    assert hs.armed
