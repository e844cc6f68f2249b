"""/diagnostics (diagnostic_msgs/DiagnosticArray) and the wall and desired-line markers (visualization_msgs)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rospy", reason="the ROS 1 node tests need rospy (Debian python3-rospy; scripts/install.sh --ros)")
pytest.importorskip("diagnostic_msgs", reason="Debian python3-diagnostic-msgs")
pytest.importorskip("visualization_msgs", reason="Debian python3-visualization-msgs")

from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String
from test_ros_nodes import Collector, cloud_msg, start_robot_state_publisher, subscribers, wait_until
from visualization_msgs.msg import Marker, MarkerArray

from vinerow.geometry import Transform, wall_from_plane
from vinerow.records import Plane
from vinerow.ros.messages import (
    DIAG_WARN,
    desired_line_points,
    diagnostic_array,
    is_no_wall,
    no_wall_msg,
    plane_from_wall_msg,
    wall_markers,
    wall_msg_from_plane,
)


def parallel_wall(camera_distance_m: float) -> Any:
    """A wall parallel to the robot, ``camera_distance_m`` in front of the default camera mount (0.29 m + that)."""
    plane = Plane(normal=np.array([0.0, 0.0, -1.0]), offset_m=camera_distance_m, inliers=1000, points=1000,
                  rms_m=0.001)
    from vinerow.config import CameraMount

    return wall_from_plane(plane, Transform.from_mount(CameraMount()), 0.0)


def test_desired_line_is_d_des_from_the_wall_abreast_of_base_link() -> None:
    wall = parallel_wall(0.41)  # 0.70 m to the right of base_link
    (x0, y0, z0), (x1, y1, z1) = desired_line_points(wall, 0.6, half_length_m=1.0)
    assert (y0, y1) == pytest.approx((-0.1, -0.1), abs=1e-9)  # 0.6 m from the wall, between it and the robot
    assert (x0, x1) == pytest.approx((-1.0, 1.0), abs=1e-9)
    assert z0 == z1 == 0.0


def test_wall_markers_plane_and_line_or_delete() -> None:
    import rospy

    wall = parallel_wall(0.31)
    arr = wall_markers(wall, 0.6, rospy.Time(5), "base_link")
    plane, line = arr.markers
    assert (plane.type, line.type) == (Marker.TRIANGLE_LIST, Marker.LINE_STRIP)
    assert len(plane.points) == 6
    assert len(line.points) == 2
    assert all(p.y == pytest.approx(-0.6, abs=1e-9) for p in plane.points)  # the square lies in the wall
    assert all(p.y == pytest.approx(0.0, abs=1e-9) for p in line.points)  # base_link is where it should be
    assert plane.header.frame_id == "base_link"
    assert plane.lifetime.to_sec() > 0
    gone = wall_markers(None, 0.6, rospy.Time(6), "base_link")
    assert [m.action for m in gone.markers] == [Marker.DELETE, Marker.DELETE]
    assert {m.ns for m in gone.markers} == {plane.ns, line.ns}


def test_no_wall_message_and_diagnostic_array() -> None:
    import rospy

    msg = no_wall_msg(rospy.Time(1), "cam")
    assert is_no_wall(msg)
    assert msg.normal_vector == []
    assert np.isnan(msg.distance)
    real = wall_msg_from_plane(Plane(normal=np.array([0.0, 0.0, -1.0]), offset_m=0.5, inliers=3, points=3,
                                     rms_m=0.0), rospy.Time(1), "cam")
    assert not is_no_wall(real)
    assert plane_from_wall_msg(real).offset_m == 0.5
    arr = diagnostic_array(rospy.Time(2), "plane_detection", DIAG_WARN, "slow", {"latency_ms_p99": "60.0"})
    (st,) = arr.status
    assert (st.name, st.level, st.message, st.hardware_id) == ("plane_detection", DIAG_WARN, "slow", "vinerow")
    assert [(kv.key, kv.value) for kv in st.values] == [("latency_ms_p99", "60.0")]


@pytest.mark.ros
@pytest.mark.timeout(180)
def test_nodes_publish_diagnostics_and_markers(ros_node: Any, roscore: str, start_node: Any) -> None:
    from test_ros_pipeline import ground, wall

    rospy = ros_node
    start_robot_state_publisher(start_node)
    start_node("plane", "__name:=plane_diag", "_diagnostics_period:=0.5")
    start_node("motion", "__name:=motion_diag", "_diagnostics_period:=0.5")
    diags = Collector(rospy, "/diagnostics", DiagnosticArray)
    markers = Collector(rospy, "/wallinfo/base_frame/markers", MarkerArray)
    state = rospy.Publisher("/robo_explorer/state", String, queue_size=1, latch=True)
    state.publish(String(data="4wd"))
    pub = rospy.Publisher("/LatCam/depth/color/points", PointCloud2, queue_size=1)
    wait_until(lambda: "/plane_diag" in subscribers(roscore, "/LatCam/depth/color/points"), 30, "plane node")
    wait_until(lambda: "/motion_diag" in subscribers(roscore, "/wallinfo/LatCam_frame"), 30, "motion node")
    wait_until(lambda: pub.get_num_connections() > 0, 10, "connection to the plane node")
    wait_until(lambda: markers.sub.get_num_connections() > 0, 10, "the marker connection")
    time.sleep(1.0)
    rng = np.random.default_rng(4)
    clouds = [wall(rng, 0.31, 0.0) for _ in range(3)] + [ground(rng)]
    for i in range(60):  # 2 s at 30 Hz: a parallel wall 0.60 m from base_link, every 10th frame the ground
        m = cloud_msg(rospy, clouds[3] if i % 10 == 9 else clouds[i % 3])
        pub.publish(m)
        time.sleep(1 / 30)
    time.sleep(1.5)

    def latest(name: str) -> dict[str, Any]:
        found = [s for a in diags.take() for s in a.status if s.name == name]
        assert found, f"no diagnostics from {name}"
        return {"level": found[-1].level, "message": found[-1].message,
                **{kv.key: kv.value for kv in found[-1].values}}

    plane = latest("plane_diag")
    print("plane diagnostics:", plane)
    keys = {"frames", "errors", "dropped", "latency_ms_p50", "latency_ms_p99", "process_ms_p99", "rejected"}
    assert keys <= set(plane)
    assert int(plane["frames"]) > 20
    assert '"tilted"' in plane["rejected"], plane
    motion = latest("motion_diag")
    print("motion diagnostics:", motion)
    for key in ("latency_ms_p99", "dropped", "walls_too_old", "ticks", "filter_distance_m", "filter_heading_deg",
                "mission_phase", "steering_mode", "safety", "decision", "filter", "controller"):
        assert key in motion, (key, motion)
    assert motion["steering_mode"] == "4wd"
    assert float(motion["filter_distance_m"]) == pytest.approx(0.6, abs=0.02)
    assert motion["walls_too_old"] == "0"
    arrays = markers.take()
    assert arrays, "no markers"
    shown = [a for a in arrays if a.markers[0].action == Marker.ADD]
    assert any(a.markers[0].action == Marker.DELETE for a in arrays)  # the ground frames: no wall, no marker
    plane_marker, line = shown[-1].markers
    assert plane_marker.header.frame_id == "base_link"
    assert np.mean([p.y for p in plane_marker.points]) == pytest.approx(-0.6, abs=0.01)
    assert np.mean([p.y for p in line.points]) == pytest.approx(0.0, abs=0.02)
    for c in (diags, markers):
        c.close()
    state.unregister()  # the latched state must not reach the other tests' nodes


def test_frame_stats_count_rejections_by_kind() -> None:
    from vinerow.ros.stats import FrameStats

    s = FrameStats()
    s.add(0.002, 0.010, seq=0)
    s.add(0.003, 0.011, seq=1, reject="tilted", text="plane normal 90.0 deg from horizontal > 30: not a wall")
    s.add(0.002, 0.012, seq=3, reject="tilted", text="plane normal 80.0 deg")
    s.error("InvalidCloud: empty", seq=4, kind="invalid_cloud")
    out = s.summary()
    assert (out["frames"], out["errors"], out["dropped"]) == (1, 3, 1)
    assert out["rejected"] == {"invalid_cloud": 1, "tilted": 2}
    assert out["last_error"] == "InvalidCloud: empty"
    assert out["latency_ms_p50"] == pytest.approx(11.0)  # rejected frames were published too: timed
