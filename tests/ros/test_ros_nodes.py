"""The vinerow ROS 1 nodes against a real roscore: topics, values, decisions, timing, bad input."""

from __future__ import annotations

import json
import math
import os
import subprocess
import threading
import time
import xmlrpc.client
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rospy", reason="the ROS 1 node tests need rospy (Debian python3-rospy; scripts/install.sh --ros)")

from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import String

from support import joy_arrays
from vinerow.io.pointcloud import encode_xyz

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]

H, W = 480, 640  # D435 depth stream as the thesis recorded it
SLOPE, D0 = 0.1, 0.6  # wall z = D0 + SLOPE * x in the camera optical frame


def wall_cloud(rng: np.random.Generator, h: int = H, w: int = W, noise_m: float = 0.002) -> np.ndarray:
    x, y = np.meshgrid(np.linspace(-0.35, 0.35, w), np.linspace(-0.5, 0.25, h))
    z = D0 + SLOPE * x + rng.normal(0.0, noise_m, x.shape)
    pts = np.stack([x, y, z], axis=-1).astype(np.float32)
    pts[::17, ::13] = np.nan  # holes, as the RealSense driver writes them
    return pts


def cloud_msg(rospy: Any, points: np.ndarray, frame_id: str = "LatCam_depth_optical_frame") -> Any:
    enc = encode_xyz(points)
    m = PointCloud2()
    m.header.stamp = rospy.Time.now()
    m.header.frame_id = frame_id
    m.height, m.width = enc.height, enc.width
    m.fields = [PointField(name=f.name, offset=f.offset, datatype=f.datatype, count=1) for f in enc.fields]
    m.is_bigendian, m.point_step, m.row_step, m.data, m.is_dense = False, 12, enc.row_step, enc.data, False
    return m


def wait_until(pred: Callable[[], bool], timeout_s: float, what: str) -> None:
    t0 = time.monotonic()
    while not pred():
        if time.monotonic() - t0 > timeout_s:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.05)


def subscribers(uri: str, topic: str) -> list[str]:
    _, _, (_pubs, subs, _srv) = xmlrpc.client.ServerProxy(uri).getSystemState("/pytest")
    return next((nodes for t, nodes in subs if t == topic), [])


class Collector:
    def __init__(self, rospy: Any, topic: str, msg_type: Any) -> None:
        self.msgs: list[Any] = []
        self.lock = threading.Lock()
        self.sub = rospy.Subscriber(topic, msg_type, self._cb, queue_size=100)

    def _cb(self, m: Any) -> None:
        with self.lock:
            self.msgs.append(m)

    def take(self) -> list[Any]:
        with self.lock:
            return list(self.msgs)

    def close(self) -> None:
        self.sub.unregister()


def alive(proc: subprocess.Popen[Any]) -> bool:
    return proc.poll() is None


def test_plane_node_wall_values_timing_and_bad_clouds(ros_node: Any, roscore: str, start_node: Any,
                                                      tmp_path: Path) -> None:
    rospy = ros_node
    from geometry_msgs.msg import Twist

    from vinerow.ros.messages import wall_class

    rng = np.random.default_rng(7)
    background_load = os.getloadavg()[0]
    proc = start_node("plane", "__name:=plane_test")
    # the whole chain: clouds -> plane node -> motion node (tf from the URDF) -> cmd_vel
    start_robot_state_publisher(start_node)
    motion = start_node("motion", "__name:=motion_chain", "_filter:=thesis")
    cmds = Collector(rospy, "/cmd_vel", Twist)
    decisions = Collector(rospy, "/motion_chain/decision", String)
    walls = Collector(rospy, "/wallinfo/LatCam_frame", wall_class())
    stats = Collector(rospy, "/plane_test/stats", String)
    pub = rospy.Publisher("/LatCam/depth/color/points", PointCloud2, queue_size=1)
    wait_until(lambda: "/plane_test" in subscribers(roscore, "/LatCam/depth/color/points"), 30, "plane node")
    wait_until(lambda: pub.get_num_connections() > 0, 10, "connection to the plane node")
    wait_until(lambda: "/motion_chain" in subscribers(roscore, "/wallinfo/LatCam_frame"), 30, "motion node")
    clouds = [cloud_msg(rospy, wall_cloud(rng)) for _ in range(4)]
    # bad input first: no z field, empty cloud, truncated data -> logged and dropped, node alive
    bad_fields = cloud_msg(rospy, wall_cloud(rng, 4, 4))
    bad_fields.fields = bad_fields.fields[:2]
    empty = cloud_msg(rospy, np.zeros((0, 3), np.float32))
    short = cloud_msg(rospy, wall_cloud(rng, 8, 8))
    short.data = short.data[:50]
    for m in (bad_fields, empty, short):
        pub.publish(m)
        time.sleep(0.15)
    # 30 Hz for 4 s
    n_sent, period = 0, 1.0 / 30.0
    t0 = time.monotonic()
    while time.monotonic() - t0 < 4.0:
        m = clouds[n_sent % len(clouds)]
        m.header.stamp = rospy.Time.now()
        pub.publish(m)
        n_sent += 1
        time.sleep(max(0.0, t0 + n_sent * period - time.monotonic()))
    time.sleep(1.5)  # let the 1 Hz stats catch up
    assert alive(proc), "plane node died"
    got = [w for w in walls.take() if len(w.normal_vector)]  # the bad clouds gave no-wall messages
    assert len(walls.take()) - len(got) >= 3
    assert len(got) >= 0.25 * n_sent, f"{len(got)} walls for {n_sent} clouds"  # the rest: skipped for newer ones
    s = math.hypot(SLOPE, 1.0)
    for w in got[-20:]:
        assert w.header.frame_id == "LatCam_depth_optical_frame"
        np.testing.assert_allclose(list(w.normal_vector), [SLOPE / s, 0.0, -1.0 / s], atol=2e-3)  # towards
        assert w.distance == pytest.approx(D0 / s, abs=2e-3)
    summary = json.loads(stats.take()[-1].data)
    print("plane node stats:", summary)
    assert summary["rejected"]["invalid_cloud"] == 3, summary
    assert "InvalidCloud" in summary["last_error"] or summary["errors"] > 3, summary
    assert summary["frames"] == len(got)
    # every cloud was fitted or skipped for a newer one (the queue of one): none waits in a backlog
    assert summary["frames"] + summary["errors"] + summary["dropped"] >= n_sent, summary
    # real time without a growing backlog: the latency does not climb over the 4 s (absolute times depend on the
    # machine's load and are not asserted here; docs/ros.md gives them, printed by this test with -s)
    if background_load <= 3.0:  # on a machine already overloaded by others the socket buffers fill: not measurable
        assert summary["latency_ms_trend"] < 20.0, summary  # a backlog grows the latency; a falling one is fine
    assert summary["process_ms_p50"] > 0.0, summary
    # the motion node saw the same walls: 0.6 m / cos from the camera + 0.29 m mount = 0.887 m from base_link.
    # The wall is turned by atan(0.1) = 5.7 deg: nx = +sin(5.7 deg) = +0.0995 in base_link (camera x = -base x),
    # between nx_in = 0.05 and nx_out = 0.15 with nx_flg never set: B.4 lines 149-153 rotate, nx > 0 -> leftRot
    # (angular.z = +0.2), through the thesis Kalman filter.
    measured = [d for d in (json.loads(m.data) for m in decisions.take()) if d["distance_m"] is not None]
    assert len(measured) >= 0.9 * len(got)  # the motion node used every wall (a few: before tf arrived)
    last = measured[-1]
    assert last["distance_m"] == pytest.approx(D0 / s + 0.29, abs=0.01), last
    assert last["nx"] == pytest.approx(SLOPE / s, abs=0.01), last
    assert last["decision"] == "leftRot", last
    assert any(c.angular.z == pytest.approx(0.2) for c in cmds.take()[-20:])
    assert alive(motion)
    # the cropped cloud is published while someone listens: finite points inside the thesis box only
    cropped = Collector(rospy, "/wallinfo/pc", PointCloud2)
    wait_until(lambda: "/pytest_probe" in "".join(subscribers(roscore, "/wallinfo/pc")), 10, "pc subscription")
    time.sleep(0.5)
    for _ in range(5):
        m = cloud_msg(rospy, wall_cloud(rng))
        pub.publish(m)
        time.sleep(0.1)
    wait_until(lambda: len(cropped.take()) > 0, 10, "a cropped cloud")
    from vinerow.io.pointcloud import decode_pointcloud2

    pc = decode_pointcloud2(cropped.take()[-1])
    assert pc.ndim == 2
    assert len(pc) > 0.8 * H * W
    assert np.all(np.isfinite(pc))
    assert np.all((pc[:, 2] > 0.1) & (pc[:, 2] < 1.0) & (pc[:, 1] > -0.6) & (pc[:, 1] < 0.3))
    for c in (walls, stats, cropped, cmds, decisions):
        c.close()


def start_robot_state_publisher(start_node: Any) -> None:
    import rosgraph

    from vinerow.ros.launch import robot_state_publisher_path
    from vinerow.ros.urdf import robot_urdf

    rsp = robot_state_publisher_path()
    assert rsp is not None, "robot_state_publisher missing: apt-get install ros-robot-state-publisher"
    rosgraph.Master("/pytest").setParam("/robot_description", robot_urdf(camera_chain=True))  # no driver here
    start_node(cmd=[rsp])


def wall_msg(rospy: Any, camera_distance_m: float, normal_away: Any) -> Any:
    from vinerow.ros.messages import wall_class

    m = wall_class()()
    m.header.stamp = rospy.Time.now()
    m.header.frame_id = "LatCam_depth_optical_frame"
    m.distance = camera_distance_m
    m.normal_vector = [-float(v) for v in normal_away]  # msg/Wall.msg: the normal towards the camera
    return m


def test_motion_node_decisions_from_walls_via_urdf_tf(ros_node: Any, roscore: str, start_node: Any) -> None:
    """Walls in the camera frame -> tf (URDF via robot_state_publisher) -> thesis controller -> cmd_vel."""
    rospy = ros_node
    from geometry_msgs.msg import PointStamped, Twist

    from vinerow.ros.messages import wall_class

    start_robot_state_publisher(start_node)
    proc = start_node("motion", "__name:=motion_test", "_filter:=none")
    decisions = Collector(rospy, "/motion_test/decision", String)
    cmds = Collector(rospy, "/cmd_vel", Twist)
    points = Collector(rospy, "/wallinfo/base_frame/point", PointStamped)
    pub = rospy.Publisher("/wallinfo/LatCam_frame", wall_class(), queue_size=10)
    wait_until(lambda: "/motion_test" in subscribers(roscore, "/wallinfo/LatCam_frame"), 30, "motion node")
    wait_until(lambda: pub.get_num_connections() > 0, 10, "connection to the motion node")

    def phase(camera_distance_m: float, normal: Any, n: int = 15) -> dict[str, Any]:
        before = len(decisions.take())
        for _ in range(n):
            pub.publish(wall_msg(rospy, camera_distance_m, normal))
            time.sleep(1 / 30)
        wait_until(lambda: len(decisions.take()) >= before + n - 2, 10, "decisions")
        return json.loads(decisions.take()[-1].data)

    # bad walls first: two-component normal, non-unit normal -> dropped, node alive
    pub.publish(wall_msg(rospy, 0.3, [1.0, 0.0]))
    pub.publish(wall_msg(rospy, 0.3, [0.0, 0.0, 3.0]))
    time.sleep(0.3)
    # the camera looks right from y = -0.29 m: a parallel wall 0.31 m from the camera is 0.60 m from base_link
    straight = phase(0.31, [0.0, 0.0, 1.0])
    assert straight["decision"] == "goStraight", straight
    assert straight["distance_m"] == pytest.approx(0.60, abs=1e-6)
    assert cmds.take()[-1].linear.x == pytest.approx(0.2)
    pt = points.take()[-1].point
    assert (pt.x, pt.y, pt.z) == pytest.approx((0.0, -0.6, 0.7), abs=1e-6)  # B.4: the wall point in base_link
    closer = phase(0.60, [0.0, 0.0, 1.0])  # 0.89 m: too far -> goCloser (linear.y = -0.2, towards the wall)
    assert closer["decision"] == "goCloser", closer
    assert cmds.take()[-1].linear.y == pytest.approx(-0.2)
    # nose turned towards the wall by 15 deg: nx out of band -> rotate away
    h = math.radians(15.0)
    turned = phase(0.31, [math.sin(h), 0.0, math.cos(h)])
    assert turned["decision"] in ("rightRot", "leftRot"), turned
    assert abs(turned["nx"]) == pytest.approx(math.sin(h), abs=1e-6)
    # walls stop: the 10 Hz timer reports "no measurement" and the controller slows, then stops
    time.sleep(1.5)
    silent = json.loads(decisions.take()[-1].data)
    assert silent["decision"] in ("slow", "stop", "goStraight"), silent
    assert silent["distance_m"] is None
    assert alive(proc)
    for c in (decisions, cmds, points):
        c.close()


def joy(rospy: Any, axes: dict[int, float] | None = None, buttons: tuple[int, ...] = ()) -> Any:
    from vinerow.ros.messages import joy_msg

    return joy_msg(rospy.Time.now(), *joy_arrays(axes, buttons))


def test_joy_node_handshake_auto_mode_and_record_toggle(ros_node: Any, roscore: str, start_node: Any,
                                                        tmp_path: Path) -> None:
    rospy = ros_node
    from geometry_msgs.msg import Twist

    from vinerow.io.bags import bag_topics
    from vinerow.ros.messages import robo_io_class

    record_dir = tmp_path / "bags"
    proc = start_node("joy", "__name:=joy_test", f"_record_dir:={record_dir}",
                      "_record_topics:=[/robo_explorer/state, /cmd_vel]")
    status = Collector(rospy, "/joy_test/status", String)
    out = Collector(rospy, "/robo_explorer/cmd_vel", Twist)
    io = Collector(rospy, "/robo_explorer/io_status", robo_io_class())
    state = Collector(rospy, "/robo_explorer/state", String)
    jpub = rospy.Publisher("/joy", __import__("sensor_msgs.msg", fromlist=["Joy"]).Joy, queue_size=10)
    cpub = rospy.Publisher("/cmd_vel", Twist, queue_size=1)
    wait_until(lambda: "/joy_test" in subscribers(roscore, "/joy"), 30, "joy node")
    wait_until(lambda: jpub.get_num_connections() > 0 and cpub.get_num_connections() > 0, 10, "connections")
    wait_until(lambda: len(state.take()) > 0, 10, "the state")
    assert state.take()[-1].data == "2wd"

    def hold(seconds: float, **kw: Any) -> None:
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            jpub.publish(joy(rospy, **kw))
            plan = Twist()
            plan.linear.x = 0.2  # the motion node's goStraight
            cpub.publish(plan)
            time.sleep(0.05)

    def last_status() -> dict[str, Any]:
        return json.loads(status.take()[-1].data)

    jpub.publish(__import__("sensor_msgs.msg", fromlist=["Joy"]).Joy())  # empty Joy: malformed, dropped
    hold(0.4)
    assert not last_status()["armed"]
    assert all(t.linear.x == 0.0 for t in out.take())
    hold(0.4, axes={4: -1.0, 5: -1.0})  # both triggers fully pressed (B.5 line 69)
    hold(0.4, buttons=(0,))  # then A
    hold(0.3)
    assert last_status()["armed"], last_status()
    hold(0.3, buttons=(7,))  # RB: auto mode (B.5 line 130)
    hold(1.2)
    st = last_status()
    assert st["auto"], st
    assert out.take()[-1].linear.x == pytest.approx(0.2 * 300.0)  # PWM = V * Vmax, ramped up (B.5)
    assert out.take()[-1].angular.z == pytest.approx(0.0)
    # B: record on -> a real rosbag record runs, the light shows it
    hold(0.3, buttons=(1,))
    hold(2.0)
    wait_until(lambda: last_status()["recording"], 5, "recording")
    assert io.take()[-1].out_0
    wait_until(lambda: any(record_dir.glob("*.bag.active")), 10, "rosbag record output")
    hold(0.3, buttons=(1,))
    hold(0.5)
    wait_until(lambda: not last_status()["recording"], 10, "recording to stop")
    assert not io.take()[-1].out_0
    wait_until(lambda: any(record_dir.glob("*.bag")), 10, "the closed bag")
    (bag,) = list(record_dir.glob("*.bag"))
    topics = {t.topic for t in bag_topics(bag)}
    assert "/cmd_vel" in topics
    assert alive(proc)
    for c in (status, out, io, state):
        c.close()


def test_odom_node_known_encoder_sequence_and_garbled_strings(ros_node: Any, roscore: str,
                                                              start_node: Any) -> None:
    rospy = ros_node
    import tf2_ros
    from nav_msgs.msg import Odometry

    from vinerow.config import RobotGeometry

    buf = tf2_ros.Buffer()
    _listener = tf2_ros.TransformListener(buf)
    proc = start_node("odom", "__name:=odom_test")
    odom = Collector(rospy, "/robo_explorer/odom", Odometry)
    enc = rospy.Publisher("/robo_explorer/enc", String, queue_size=100)
    st = rospy.Publisher("/robo_explorer/state", String, queue_size=1, latch=True)
    wait_until(lambda: "/odom_test" in subscribers(roscore, "/robo_explorer/enc"), 30, "odom node")
    wait_until(lambda: enc.get_num_connections() > 0 and st.get_num_connections() > 0, 10, "connections")
    st.publish(String(data="2wd"))
    time.sleep(0.3)
    lines = [f"{100.0 + 0.1 * i:.3f}, {100 * i}, {100 * i}, {100 * i}, {100 * i}, {i}" for i in range(10)]
    garbled = ["hello", "1.0, 2, 3", "101.05, a, b, c, d, 1", "nan, 1, 2, 3, 4, 5", ""]
    for i, line in enumerate(lines):
        enc.publish(String(data=line))
        if i == 4:
            for g in garbled:
                enc.publish(String(data=g))
        time.sleep(0.02)
    wait_until(lambda: len(odom.take()) >= 9, 10, "odometry")
    o = odom.take()[-1]
    expected_x = 900 * RobotGeometry().metres_per_tick  # 9 intervals of 100 ticks on every wheel, straight
    assert o.pose.pose.position.x == pytest.approx(expected_x, rel=1e-6)
    assert o.pose.pose.position.y == pytest.approx(0.0, abs=1e-9)
    assert o.twist.twist.linear.x == pytest.approx(100 * RobotGeometry().metres_per_tick / 0.1, rel=1e-3)
    assert o.header.frame_id == "odom"
    assert o.child_frame_id == "base_link"
    # the tf odom -> base_link is broadcast too
    enc.publish(String(data=f"{101.0:.3f}, 1000, 1000, 1000, 1000, 10"))
    x_tf = 1000 * RobotGeometry().metres_per_tick

    def tf_x() -> float:
        if not buf.can_transform("odom", "base_link", rospy.Time(0)):
            return math.nan
        return float(buf.lookup_transform("odom", "base_link", rospy.Time(0)).transform.translation.x)

    wait_until(lambda: abs(tf_x() - x_tf) < 1e-6, 10, "tf odom -> base_link at the last pose")
    assert alive(proc)
    odom.close()


class ScriptedPad:
    """A Gamepad (vinerow.vehicle.teleop protocol) replaying a fixed sequence of states."""

    def __init__(self, states: list[tuple[tuple[float, ...], tuple[int, ...]]]) -> None:
        self.states = states
        self.i = 0
        self.closed = False

    def read(self, now_s: float) -> Any:
        from vinerow.vehicle.teleop import JoyState

        axes, buttons = self.states[min(self.i, len(self.states) - 1)]
        self.i += 1
        return JoyState(now_s, axes, buttons)

    def close(self) -> None:
        self.closed = True


def test_gamepad_node_publishes_joy_on_change_and_autorepeat(ros_node: Any, roscore: str, start_node: Any,
                                                            tmp_path: Path) -> None:
    rospy = ros_node
    from sensor_msgs.msg import Joy

    from vinerow.ros.gamepad_node import GamepadNode

    # without a pad (no evdev device here) the node stays up and keeps trying
    proc = start_node("gamepad", "__name:=gamepad_test", "_device:=/dev/input/nonexistent")
    got = Collector(rospy, "/joy", Joy)
    rest = ((0.0,) * 4 + (1.0, 1.0, 0.0, 0.0), (0,) * 15)
    pressed = ((0.0,) * 4 + (-1.0, -1.0, 0.0, 0.0), (1,) + (0,) * 14)
    pad = ScriptedPad([rest] * 10 + [pressed] * 10 + [rest] * 40)
    node = GamepadNode(rospy, pad=pad)
    wait_until(lambda: pad.i >= 60, 10, "the scripted pad to be read")
    time.sleep(0.3)
    node.timer.shutdown()
    msgs = got.take()
    axes = [tuple(m.axes) for m in msgs]
    assert pressed[0] in axes
    assert axes[-1] == rest[0]
    assert list(msgs[axes.index(pressed[0])].buttons) == list(pressed[1])
    # 60 polls at 50 Hz = 1.2 s: the changes plus the 20 Hz repeats, not one message per poll
    assert 15 <= len(msgs) <= 45, len(msgs)

    def log() -> str:
        return "\n".join(p.read_text() for p in tmp_path.glob("gamepad_*.log"))

    wait_until(lambda: "no gamepad" in log(), 60, "the gamepad node to say it has no pad")  # slow start under load
    assert alive(proc)
    got.close()


def test_ros_up_starts_the_pipeline_and_stops_it(ros_node: Any, roscore: str, start_node: Any) -> None:
    import signal

    master = xmlrpc.client.ServerProxy(roscore)

    def node_names() -> set[str]:
        _, _, (pubs, subs, _srv) = master.getSystemState("/pytest")
        return {n for _, nodes in pubs + subs for n in nodes}

    proc = start_node("up", "plane", "motion")
    wanted = {"/plane_detection", "/motion_control", "/robot_state_publisher"}
    wait_until(lambda: wanted <= node_names(), 40, f"{wanted} to come up")
    code, _, urdf = master.getParam("/pytest", "/robot_description")
    assert code == 1
    assert "LatCam_link" in urdf  # the mount; the optical chain is the RealSense driver's
    proc.send_signal(signal.SIGINT)
    proc.wait(20)
    # every child went with it: their XML-RPC servers are gone
    from ros_helpers import node_alive

    wait_until(lambda: not any(node_alive(roscore, n) for n in wanted), 15, "the nodes to stop")


def test_software_in_the_loop_sim_drives_the_real_nodes(ros_node: Any, roscore: str, start_node: Any) -> None:
    """vinerow ros sim + plane, motion, joy, odom: the simulated robot follows the row on /robo_explorer/cmd_vel."""
    rospy = ros_node
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry

    start_robot_state_publisher(start_node)
    truth = Collector(rospy, "/sim/ground_truth", Odometry)
    odom = Collector(rospy, "/robo_explorer/odom", Odometry)
    status = Collector(rospy, "/control_joy/status", String)
    decisions = Collector(rospy, "/motion_control/decision", String)
    robot_cmd = Collector(rospy, "/robo_explorer/cmd_vel", Twist)
    for node in ("plane", "motion", "joy", "odom"):
        start_node(node)
    wait_until(lambda: "/control_joy" in subscribers(roscore, "/joy"), 40, "the control joy node")
    sim = start_node("sim", "__name:=sil_sim", "_laser:=false")  # private params persist per node name
    wait_until(lambda: len(truth.take()) > 0, 30, "the simulator")
    start = truth.take()[-1].pose.pose.position
    wait_until(lambda: bool(status.take()) and json.loads(status.take()[-1].data)["auto"], 20,
               "the scripted pad to arm the robot and switch auto mode on")
    def moved() -> float:
        end = truth.take()[-1].pose.pose.position
        return math.hypot(end.x - start.x, end.y - start.y)

    def diagnostics() -> str:
        last = decisions.take()[-1].data if decisions.take() else "no decision"
        return f"moved {moved():.2f} m; joy {status.take()[-1].data}; motion {last}"

    # goStraight starts at once; a goCloser/goFurther or a rotation first changes the steering mode
    # (B.5 securetime 5 s, then the simulated wheels turn for 5 s), so allow for one mode change
    try:
        wait_until(lambda: moved() > 0.3, 25, "the simulated robot to drive 0.3 m")
    except AssertionError as exc:
        raise AssertionError(f"{exc}: {diagnostics()}") from None
    assert alive(sim)
    moved_m = moved()
    # the odometry node integrated the simulated encoders: same distance within 10 %
    o0 = odom.take()[0].pose.pose.position
    o1 = odom.take()[-1].pose.pose.position
    assert math.hypot(o1.x - o0.x, o1.y - o0.y) == pytest.approx(moved_m, rel=0.15, abs=0.05), diagnostics()
    for c in (truth, odom, status, decisions, robot_cmd):
        c.close()


def test_vinerow_sim_ros_publishes_the_robot_topics_and_ends(ros_node: Any, roscore: str, start_node: Any) -> None:
    import sys

    from sensor_msgs.msg import LaserScan

    rospy = ros_node
    clouds = Collector(rospy, "/LatCam/depth/color/points", PointCloud2)
    scans = Collector(rospy, "/m2wr/laser/scan", LaserScan)
    enc = Collector(rospy, "/robo_explorer/enc", String)
    proc = start_node(cmd=[sys.executable, "-m", "vinerow", "sim", "--ros", "--max-time", "3"])
    wait_until(lambda: proc.poll() is not None, 40, "vinerow sim --ros --max-time 3 to end")
    assert proc.returncode == 0
    from vinerow.io.pointcloud import decode_pointcloud2
    from vinerow.ros.messages import parse_enc_string

    assert len(clouds.take()) > 10
    pts = decode_pointcloud2(clouds.take()[-1])
    assert pts.shape == (480, 640, 3)
    assert np.isfinite(pts[..., 2]).mean() > 0.5
    assert len(scans.take()) > 5
    assert len(scans.take()[-1].ranges) == 720
    stamps = [parse_enc_string(m.data)[0] for m in enc.take()]
    assert len(stamps) > 10
    assert stamps == sorted(stamps)
    for c in (clouds, scans, enc):
        c.close()


def test_recorded_bag_of_live_clouds_replays_offline(ros_node: Any, roscore: str, tmp_path: Path) -> None:
    """BagRecorder runs Debian's rosbag record; vinerow replay reads that bag (interop with ROS's own writer)."""
    rospy = ros_node
    from vinerow.io.replay import replay_bag
    from vinerow.ros.recorder import BagRecorder

    topic = "/recorded/points"
    pub = rospy.Publisher(topic, PointCloud2, queue_size=5)
    rec = BagRecorder(tmp_path / "bags", [topic], prefix="live", node_name="pytest_record",
                      log=tmp_path / "record.log")
    rec.start()
    try:
        wait_until(lambda: "/pytest_record" in subscribers(roscore, topic), 20, "rosbag record to subscribe")
        wait_until(lambda: pub.get_num_connections() > 0, 10, "the recorder's connection")
        rng = np.random.default_rng(11)
        for _ in range(30):
            pub.publish(cloud_msg(rospy, wall_cloud(rng, 120, 160)))
            time.sleep(1 / 30)
        time.sleep(0.5)
    finally:
        rec.stop()
    assert not rec.recording
    (bag,) = list((tmp_path / "bags").glob("live*.bag"))
    result = replay_bag(bag, topic=topic)
    assert len(result.frames) >= 25
    s = math.hypot(SLOPE, 1.0)
    for f in result.frames:
        assert f.plane is not None
        np.testing.assert_allclose(f.plane.normal, [SLOPE / s, 0.0, -1.0 / s], atol=3e-3)
        assert f.plane.offset_m == pytest.approx(D0 / s, abs=3e-3)
    pub.unregister()
