"""Replay that explains itself: rejected planes by reason, the robot's recorded decisions, the initial state,
Fig. 4.7 without measurements, and the scene in the MCAP (tf, decimated cloud, plane marker)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from replay_bags import (
    ON_LINE,
    robot_bag,
    robot_recording,
    tilted_frames,
    wall_cloud,
    wall_frames,
)
from vinerow.config import CameraMount
from vinerow.control.safety import SafetyConfig, distance_heading_danger, wall_danger
from vinerow.errors import BagError, InputError
from vinerow.io.bags import write_cloud_bag
from vinerow.io.recorded import RECORDED_CMD_VEL_TOPIC, RECORDED_DECISION_TOPIC, parse_decision, read_recording
from vinerow.io.replay import (
    CLOUD_RATE_HZ,
    TOPIC_CLOUD,
    TOPIC_MARKER,
    TOPIC_PLANE,
    TOPIC_TF_STATIC,
    _CloudKeeper,
    decimate,
    make_pipeline,
    rejection,
    replay_bag,
    seed_controller,
    write_mcap,
    write_outputs,
)
from vinerow.pipeline import PipelineConfig, RowPipeline
from vinerow.records import Plane

# --- rejected planes ------------------------------------------------------------------------


def test_tilted_planes_are_found_rejected_counted_and_warned(tmp_path: Path) -> None:
    result = replay_bag(write_cloud_bag(tmp_path / "tilt.bag", tilted_frames(6)))
    s = result.summary()
    assert (s["frames"], s["frames_with_plane"], s["frames_measured"]) == (6, 6, 0)
    assert s["rejected"] == {"tilt": 6}
    assert s["no_plane"] == {}
    assert all(f.rejected == "tilt" and not f.measured for f in result.frames)
    warnings = s["warnings"]
    assert any(w.startswith("6 of 6 planes found were rejected") and "45.0 deg from horizontal" in w
               for w in warnings)
    assert any(w.startswith("no frame gave a wall measurement") for w in warnings)


def test_good_walls_have_no_rejection_and_frames_without_plane_are_counted_apart(tmp_path: Path) -> None:
    far = (np.random.default_rng(0).normal(size=(60, 80, 3)) * 0.1 + np.array([0, 0, 3.0])).astype(np.float32)
    result = replay_bag(write_cloud_bag(tmp_path / "r.bag", [*wall_frames(4), (1700000001.0, far)]))
    s = result.summary()
    assert s["rejected"] == {}
    assert s["frames_measured"] == 4
    assert set(s["no_plane"]) <= {"InvalidCloud", "PlaneNotFound"}
    assert sum(s["no_plane"].values()) == 1
    assert not any("rejected" in w for w in s["warnings"])


def partial_cloud() -> np.ndarray:
    """The wall in the left 12 of 80 columns only (the edge of a gap): 15 % of the view."""
    cloud = wall_cloud(np.random.default_rng(1))
    cloud[:, 12:] = np.nan
    return cloud


@pytest.mark.parametrize(("config", "cloud", "key"), [
    (PipelineConfig(min_inliers=100_000), wall_cloud(np.random.default_rng(1)), "min_inliers"),
    (PipelineConfig(), partial_cloud(), "view_coverage"),
    (PipelineConfig(max_wall_tilt_deg=5.0), wall_cloud(np.random.default_rng(1), slope=0.0)
     @ np.array([[1, 0, 0], [0, math.cos(0.3), -math.sin(0.3)], [0, math.sin(0.3), math.cos(0.3)]],
                dtype=np.float32).T, "tilt"),
])
def test_each_pipeline_rejection_gets_its_key(config: PipelineConfig, cloud: np.ndarray, key: str) -> None:
    out = RowPipeline(config, np.random.default_rng(0)).process_cloud(cloud, 1.0)
    assert out.plane is not None, out.error
    assert rejection(out.plane, out.wall, out.error) == key, out.error


def test_rejection_table_knows_the_safety_screen_and_degenerate_support() -> None:
    plane = Plane(np.array([0.0, 0.0, -1.0]), 0.6, 1000, 1200, 0.001)
    safety = SafetyConfig()
    assert rejection(plane, None, distance_heading_danger(0.01, 0.0, safety)[0]) == "too_close"
    assert rejection(plane, None, distance_heading_danger(50.0, 0.0, safety)[0]) == "too_far"
    assert rejection(plane, None, distance_heading_danger(0.6, 89.0, safety)[0]) == "across_row"
    from support import wall

    assert rejection(plane, None, wall_danger(wall(0.6, 80.0), safety)[0]) == "across_row"
    assert rejection(None, None, "PlaneNotFound: the 40 inliers lie along a line (...)") == "degenerate_support"
    assert rejection(None, None, "PlaneNotFound: no consensus") == ""
    assert rejection(plane, None, "something new") == "other"
    assert rejection(plane, None, "") == ""


# --- the robot's recording --------------------------------------------------------------------


def test_fresh_replay_says_how_far_it_is_from_the_robot_and_bag_state_reproduces_it(tmp_path: Path) -> None:
    bag = robot_bag(tmp_path / "robot.bag", 20)
    fresh = replay_bag(bag)
    s = fresh.summary()
    dec = s["recorded"]["decisions"]
    assert dec["topic"] == RECORDED_DECISION_TOPIC
    assert (dec["recorded"], dec["compared"]) == (20, 20)
    assert dec["agreement_pct"] < 100.0
    assert dec["first_disagreement"] == {"frame": 0, "stamp": pytest.approx(1700000000.0), "time_s": 0.0,
                                         "recorded": "goStraight", "replayed": "goCloser"}
    assert s["initial_state"]["used"] == "fresh"
    assert s["initial_state"]["recorded_estimate"]["distance_m"] == pytest.approx(0.6, abs=0.01)
    assert any("fresh filter, although the bag holds the robot's recorded estimate" in w for w in s["warnings"])

    seeded = replay_bag(bag, initial_state="bag")
    s = seeded.summary()
    assert s["recorded"]["decisions"]["agreement_pct"] == 100.0
    assert s["recorded"]["decisions"]["first_disagreement"] is None
    assert s["recorded"]["commands"]["agreement_pct"] == 100.0
    assert s["initial_state"]["used"] == "bag"
    assert s["initial_state"]["estimate"] == s["initial_state"]["recorded_estimate"]
    assert not any("fresh filter" in w for w in s["warnings"])
    assert "first recorded estimate" in seeded.initial_state_note()


def test_a_recording_without_filtered_heading_starts_from_the_raw_heading(tmp_path: Path) -> None:
    bag = robot_bag(tmp_path / "robot.bag", 10, with_filtered_heading=False)
    result = replay_bag(bag, initial_state="bag")
    assert result.initial_estimate is not None
    assert result.initial_estimate.heading_source == "raw"
    assert "raw heading" in result.initial_state_note()
    assert result.summary()["recorded"]["decisions"]["agreement_pct"] == 100.0


def test_commands_alone_are_compared_by_receive_time(tmp_path: Path) -> None:
    frames = wall_frames(8, **ON_LINE)
    extra = robot_recording(frames)
    del extra[RECORDED_DECISION_TOPIC]
    result = replay_bag(write_cloud_bag(tmp_path / "cmd.mcap", frames, extra=extra))
    s = result.summary()
    assert s["recorded"]["decisions"] is None
    cmd = s["recorded"]["commands"]
    assert (cmd["topic"], cmd["recorded"], cmd["compared"]) == (RECORDED_CMD_VEL_TOPIC, 8, 8)
    assert cmd["first_disagreement"]["recorded"] == "vx +0.200 vy +0.000 wz +0.000"
    assert cmd["first_disagreement"]["replayed"] == "vx +0.000 vy -0.200 wz +0.000"
    with pytest.raises(BagError, match="no /motion_control/decision topic"):
        replay_bag(tmp_path / "cmd.mcap", initial_state="bag")


def test_a_bag_without_recording_says_so(tmp_path: Path) -> None:
    result = replay_bag(write_cloud_bag(tmp_path / "plain.bag", wall_frames(3)))
    s = result.summary()
    assert s["recorded"] == {"decisions": None, "commands": None}
    assert s["initial_state"] == {"used": "fresh", "estimate": None, "recorded_estimate": None}
    assert result.initial_state_note() == "initial state: fresh filter (the bag has no recorded estimate)"


def test_recorded_topics_are_read_from_renamed_topics_and_bad_messages_counted(tmp_path: Path) -> None:
    from rosbags.typesys import Stores, get_typestore

    String = get_typestore(Stores.ROS1_NOETIC).types["std_msgs/msg/String"]
    frames = wall_frames(3, **ON_LINE)
    decisions = robot_recording(frames)[RECORDED_DECISION_TOPIC][1]
    junk = (frames[0][0] + 0.001, String(data="{not json"))
    bag = write_cloud_bag(tmp_path / "ns.bag", frames, extra={"/robot/decision": ("std_msgs/msg/String",
                                                                                 [junk, *decisions])})
    rec = read_recording(bag, decision_topic="/robot/decision")
    assert rec.decision_topic == "/robot/decision"
    assert (len(rec.decisions), rec.unreadable) == (3, 1)
    result = replay_bag(bag, decision_topic="/robot/decision")
    assert result.summary()["recorded"]["decisions"]["compared"] == 3
    assert any("1 recorded decision/cmd_vel messages could not be read" in w for w in result.summary()["warnings"])


def test_parse_decision_accepts_json_and_bare_names() -> None:
    d = parse_decision('{"stamp": 5.0, "decision": "goStraight", "vx": 0.2, "vy": 0, "wz": 0, '
                       '"filtered_distance_m": 0.61, "filtered_heading_deg": 1.5}', 5.01)
    assert d is not None
    assert (d.stamp_s, d.decision, d.command) == (5.0, "goStraight", (0.2, 0.0, 0.0))
    assert d.estimate is not None
    assert (d.estimate.distance_m, d.estimate.heading_deg, d.estimate.decision) == (0.61, 1.5, "goStraight")
    bare = parse_decision("goCloser", 3.0)
    assert bare is not None
    assert (bare.stamp_s, bare.decision, bare.estimate) == (None, "goCloser", None)
    assert parse_decision("[1, 2]", 1.0) is None
    assert parse_decision("not a decision", 1.0) is None


def test_seed_controller_sets_the_thesis_flags_a_decision_leaves() -> None:
    pipe: Any = make_pipeline()
    c = pipe.controller
    for decision, flags in (("goStraight", (True, True)), ("goCloser", (False, True)), ("leftRot", (False, False)),
                            ("goFurther", (False, True))):
        seed_controller(c, decision)
        assert (c.d_flg, c.nx_flg) == flags
    seed_controller(c, "stop")  # leaves them
    assert (c.d_flg, c.nx_flg) == (False, True)
    seed_controller(object(), "goStraight")  # another controller: nothing to set


def test_bad_replay_options_are_input_errors(tmp_path: Path) -> None:
    bag = write_cloud_bag(tmp_path / "r.bag", wall_frames(2))
    with pytest.raises(InputError, match="initial_state must be one of fresh, bag"):
        replay_bag(bag, initial_state="warm")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="cloud_stride must be an integer >= 0"):
        replay_bag(bag, cloud_stride=-1)
    with pytest.raises(InputError, match="cannot seed a given pipeline"):
        replay_bag(robot_bag(tmp_path / "robot.bag", 3), initial_state="bag", pipeline=make_pipeline())


# --- the MCAP scene ----------------------------------------------------------------------------


def test_decimate_and_cloud_rate() -> None:
    pts = np.arange(6 * 8 * 3, dtype=np.float32).reshape(6, 8, 3)
    pts[0, 0] = np.nan
    out = decimate(pts, 2)
    assert out.shape == (3 * 4 - 1, 3)
    np.testing.assert_array_equal(out[0], pts[0, 2])
    assert decimate(pts.reshape(-1, 3), 2).shape == (12 - 1, 3)
    keeper = _CloudKeeper(4)
    kept = [keeper.take(pts, i / 30.0) is not None for i in range(31)]
    assert sum(kept) == int(CLOUD_RATE_HZ) + 1  # 0, 0.2, ... 1.0 s
    assert _CloudKeeper(0).take(pts, 0.0) is None


def _read_mcap(path: Path) -> dict[str, list[Any]]:
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    out: dict[str, list[Any]] = {}
    with Reader(path) as r:
        for c in r.connections:
            ts.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        types = {c.topic: c.msgtype for c in r.connections}
        out["types"] = [types]
        for c, _, raw in r.messages():
            out.setdefault(c.topic, []).append(ts.deserialize_cdr(raw, c.msgtype))
    return out


def test_mcap_carries_tf_decimated_cloud_and_plane_marker(tmp_path: Path) -> None:
    from vinerow.io.pointcloud import decode_pointcloud2

    bag = write_cloud_bag(tmp_path / "mixed.bag", [*wall_frames(7), *tilted_frames(3, t0=1700000000.3)])
    result = replay_bag(bag, cloud_stride=4)
    msgs = _read_mcap(write_outputs(result, tmp_path / "out").mcap)
    types = msgs["types"][0]
    assert types[TOPIC_TF_STATIC] == "tf2_msgs/msg/TFMessage"
    assert types[TOPIC_CLOUD] == "sensor_msgs/msg/PointCloud2"
    assert types[TOPIC_MARKER] == "visualization_msgs/msg/Marker"
    (tf,) = msgs[TOPIC_TF_STATIC]
    (t,) = tf.transforms
    mount = CameraMount()
    assert (t.header.frame_id, t.child_frame_id) == (mount.base_frame, mount.camera_frame)
    tr, q = t.transform.translation, t.transform.rotation
    assert (tr.x, tr.y, tr.z) == pytest.approx(mount.translation_m)
    assert (q.x, q.y, q.z, q.w) == pytest.approx(mount.quaternion_xyzw)
    clouds = msgs[TOPIC_CLOUD]
    assert len(clouds) == 2  # 10 frames at 30 Hz: 0 s and 0.2 s
    assert clouds[0].header.frame_id == mount.camera_frame
    pts = decode_pointcloud2(clouds[0])
    assert pts.shape == (15 * 20, 3)  # 60 x 80 every 4th pixel
    np.testing.assert_allclose(pts, result.frames[0].cloud)
    markers = msgs[TOPIC_MARKER]
    assert len(markers) == 10
    m0, p0 = markers[0], result.frames[0].plane
    assert p0 is not None
    assert (m0.type, m0.action, m0.header.frame_id) == (m0.CUBE, m0.ADD, mount.camera_frame)
    pos = np.array([m0.pose.position.x, m0.pose.position.y, m0.pose.position.z])
    np.testing.assert_allclose(pos, -p0.offset_m * p0.normal, atol=1e-9)  # on the plane, nearest the camera
    np.testing.assert_allclose(pos @ p0.normal + p0.offset_m, 0.0, atol=1e-9)
    from scipy.spatial.transform import Rotation

    o = m0.pose.orientation
    np.testing.assert_allclose(Rotation.from_quat([o.x, o.y, o.z, o.w]).apply([0, 0, 1]), p0.normal, atol=1e-9)
    assert m0.color.g > m0.color.r  # used: green
    assert markers[-1].color.r > markers[-1].color.g  # tilted, rejected: red
    assert len(msgs[TOPIC_PLANE]) == 10


def test_mcap_marker_is_deleted_without_plane_and_no_cloud_with_stride_0(tmp_path: Path) -> None:
    far = (np.random.default_rng(0).normal(size=(60, 80, 3)) * 0.1 + np.array([0, 0, 3.0])).astype(np.float32)
    bag = write_cloud_bag(tmp_path / "r.bag", [*wall_frames(2), (1700000001.0, far)])
    result = replay_bag(bag, cloud_stride=0)
    msgs = _read_mcap(write_mcap(result, tmp_path / "r.mcap"))
    assert TOPIC_CLOUD not in msgs["types"][0]
    last = msgs[TOPIC_MARKER][-1]
    assert last.action == last.DELETE


# --- Fig. 4.7 -------------------------------------------------------------------------------------


@pytest.fixture
def saved(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    """The figures write_outputs draws (kept open for inspection)."""
    from vinerow.io import plots

    figs: list[Any] = []
    real = plots.save

    def keep(fig: Any, path: Path, dpi: int = 110) -> Path:
        figs.append(fig)
        fig.savefig(path, dpi=dpi)
        return path

    monkeypatch.setattr(plots, "save", keep)
    yield figs
    monkeypatch.setattr(plots, "save", real)
    import matplotlib.pyplot as plt

    for f in figs:
        plt.close(f)


def _finite_lines(ax: Any) -> list[str]:
    return [str(line.get_label()) for line in ax.get_lines() if np.isfinite(np.asarray(line.get_ydata(), float)).any()]


def test_fig_4_7_without_measurements_says_so(tmp_path: Path, saved: list[Any]) -> None:
    result = replay_bag(write_cloud_bag(tmp_path / "tilt.bag", tilted_frames(5)))
    write_outputs(result, tmp_path / "out")
    (fig,) = saved
    for ax in fig.axes[:2]:
        assert _finite_lines(ax) == []  # no flat filtered line, no measured points
        legend = ax.get_legend()
        labels = [] if legend is None else [t.get_text() for t in legend.get_texts()]
        assert "measured" not in labels
        assert "filtered" not in labels
        assert any("no measured wall in this bag: 5 planes rejected (tilt 5)" in t.get_text() for t in ax.texts)


def test_fig_4_7_shows_measured_points_and_shades_rejected_frames(tmp_path: Path, saved: list[Any]) -> None:
    bag = write_cloud_bag(tmp_path / "mixed.bag", [*wall_frames(6), *tilted_frames(3, t0=1700000000.25)])
    write_outputs(replay_bag(bag), tmp_path / "out")
    (fig,) = saved
    for ax in fig.axes[:2]:
        assert "measured" in _finite_lines(ax)
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert labels[:2] == ["measured", "filtered"]
        assert "plane rejected" in labels
        measured = next(line for line in ax.get_lines() if line.get_label() == "measured")
        assert np.isfinite(np.asarray(measured.get_ydata(), float)).sum() == 6
        assert not any("no measured wall" in t.get_text() for t in ax.texts)
