"""The record toggle's bags fit a disk: decimated clouds, lz4 chunks, split files, a size budget; they still replay."""

from __future__ import annotations

import json
import math
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vinerow.errors import ConfigError, InvalidCloud

SLOPE, D0 = 0.1, 0.6  # wall z = D0 + SLOPE * x in the camera optical frame


class _Msg:
    """The PointCloud2 attributes decimate_cloud reads (no ROS needed)."""

    def __init__(self, h: int = 1, w: int = 1, step: int = 1, pad: int = 0) -> None:
        self.header, self.fields, self.is_bigendian, self.is_dense = "hdr", ["x"], False, False
        self.height, self.width, self.point_step, self.row_step = h, w, step, w * step + pad
        self.data = np.arange(h * self.row_step, dtype=np.uint32).astype(np.uint8).tobytes()


def test_decimate_cloud_keeps_every_stride_th_row_and_column() -> None:
    from vinerow.ros.recorder import decimate_cloud

    m = _Msg(6, 8, 4, pad=4)  # row_step has 4 padding bytes, dropped in the copy
    out = decimate_cloud(m, 2)
    assert (out.height, out.width, out.point_step, out.row_step) == (3, 4, 4, 16)
    src = np.frombuffer(m.data, np.uint8).reshape(6, m.row_step)[:, :32].reshape(6, 8, 4)
    np.testing.assert_array_equal(np.frombuffer(out.data, np.uint8).reshape(3, 4, 4), src[::2, ::2])
    assert out.header == "hdr"
    assert decimate_cloud(m, 1) is m
    flat = decimate_cloud(_Msg(1, 10, 12), 3)  # an unorganized cloud: every third point
    assert (flat.height, flat.width) == (1, 4)


def test_decimate_cloud_rejects_short_data() -> None:
    from vinerow.ros.recorder import decimate_cloud

    m = _Msg(4, 4, 4)
    m.data = m.data[:-1]
    with pytest.raises(InvalidCloud, match="does not hold 4 x 4 points"):
        decimate_cloud(m, 2)


def test_recorder_command_lz4_split_and_bad_settings(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from vinerow.ros import recorder

    monkeypatch.setattr(recorder.shutil, "which", lambda _name: "/usr/bin/rosbag")
    cmd = recorder.BagRecorder(tmp_path, ["/a"], max_mb=100.0, split_mb=256.0).command()
    assert cmd[:2] == ["/usr/bin/rosbag", "record"]
    assert "--lz4" in cmd
    assert "--split" in cmd
    assert "--size=100" in cmd  # a file is never larger than the whole budget
    assert recorder.DEFAULT_TOPICS[0] == recorder.RECORD_CLOUD
    assert "/LatCam/depth/color/points" not in recorder.DEFAULT_TOPICS  # full clouds: 100 MB/s
    assert "--lz4" not in recorder.BagRecorder(tmp_path, ["/a"], compression="none").command()
    for kw, match in (({"max_mb": 0.0}, "max_mb"), ({"split_mb": -1.0}, "split_mb"),
                      ({"compression": "zip"}, "compression")):
        with pytest.raises(ConfigError, match=match):
            recorder.BagRecorder(tmp_path, ["/a"], **kw)
    with pytest.raises(ConfigError, match="at least one topic"):
        recorder.BagRecorder(tmp_path, [])


@pytest.mark.ros
@pytest.mark.timeout(180)
def test_record_toggle_decimates_compresses_splits_stops_at_budget_and_replays(
        ros_node: Any, roscore: str, start_node: Any, tmp_path: Path) -> None:
    pytest.importorskip("rospy")
    from ros_helpers import Collector, Driver, cloud_msg, wait_until
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import String

    from vinerow.io.replay import replay_bag
    from vinerow.ros.topics import RECORD_CLOUD

    rospy = ros_node
    bags = tmp_path / "bags"
    budget_mb = 4.0
    start_node("joy", f"_record_dir:={bags}", f"_record_max_mb:={budget_mb}", "_record_split_mb:=1.0")
    status = Collector(rospy, "/control_joy/status", String)
    drv = Driver(rospy)
    pub = rospy.Publisher("/LatCam/depth/color/points", PointCloud2, queue_size=2)
    stop = threading.Event()
    sent = [0, 0]  # clouds, bytes

    def feed() -> None:
        rng = np.random.default_rng(5)
        x, y = np.meshgrid(np.linspace(-0.35, 0.35, 640), np.linspace(-0.5, 0.25, 480))
        while not stop.is_set():
            pts = np.stack([x, y, D0 + SLOPE * x + rng.normal(0, 0.002, x.shape)], axis=-1).astype(np.float32)
            pts[::17, ::13] = np.nan
            m = cloud_msg(rospy, pts)
            pub.publish(m)
            sent[0] += 1
            sent[1] += len(m.data)
            time.sleep(1 / 30)

    feeder = threading.Thread(target=feed, daemon=True)
    try:
        drv.arm_and_drive()

        def last() -> dict[str, Any]:
            return dict(json.loads(status.take()[-1].data))

        feeder.start()
        drv.press(0.4, buttons=(1,))  # B: record on
        wait_until(lambda: last()["recording"], 20, "recording")
        t0, sent0 = time.monotonic(), sent[1]
        wait_until(lambda: last()["record"] and not last()["recording"], 60, "the budget to stop the recording")
        took = time.monotonic() - t0
        assert last()["record"]  # the toggle is still on: the budget stopped it
        time.sleep(1.0)
        assert not last()["recording"]  # and it stays stopped
        full_mb = (sent[1] - sent0) / 1e6
    finally:
        stop.set()
        if feeder.is_alive():
            feeder.join(5)
        drv.stop()
        status.close()
        pub.unregister()
    files = sorted(bags.glob("vinerow_*.bag"))
    assert not list(bags.glob("*.active"))
    total_mb = sum(f.stat().st_size for f in files) / 1e6
    print(f"recorded {total_mb:.2f} MB in {len(files)} files in {took:.1f} s while {full_mb:.1f} MB of clouds "
          f"were published ({sent[0]} clouds)")
    assert len(files) >= 2  # split at 1 MB
    assert total_mb <= budget_mb + 1.5  # one split file's worth of slack: the budget is checked at 10 Hz
    assert total_mb < full_mb / 5
    info = subprocess.run(["rosbag", "info", str(files[0])], capture_output=True, text=True, timeout=60).stdout
    assert "lz4" in info, info
    assert RECORD_CLOUD in info
    head = subprocess.run(["rostopic", "echo", "-b", str(files[0]), "-n", "1", "--noarr", RECORD_CLOUD],
                          capture_output=True, text=True, timeout=60).stdout
    assert "height: 240" in head, head  # every second row and column of 640 x 480
    assert "width: 320" in head
    result = replay_bag(files[0])  # the bag's one PointCloud2 topic
    assert result.report.topic == RECORD_CLOUD
    assert len(result.frames) >= 2
    s = math.hypot(SLOPE, 1.0)
    for f in result.frames:
        assert f.plane is not None
        np.testing.assert_allclose(f.plane.normal, [SLOPE / s, 0.0, -1.0 / s], atol=5e-3)
        assert f.plane.offset_m == pytest.approx(D0 / s, abs=5e-3)
