"""Benchmark: ``vinerow replay`` throughput on 640x480 frames, against the ROS 1 way of reading the same bag.

    .venv/bin/python bench/replay.py [--frames 150] [--repeats 3] [--peer-frames 3]

Frames: synthetic D435 side views of a vine wall at 0.6 m (640x480, x y z rgb
float32, point_step 16, NaN holes, 2 mm noise), written by ``rosbags`` as a
ROS 1 ``.bag``, a ROS 2 sqlite3 bag and a ROS 2 MCAP bag (one at a time, in a
temporary folder).  For each bag:

- ``replay``: :func:`vinerow.io.replay.replay_bag` with the default pipeline
  (read, decode, thesis crop, plane fit, wall, thesis filter and controller),
  frames per second of the whole loop (median and best of ``--repeats``
  runs: the machine is shared); the target is >= 100 frames/s;
- ``read+decode``: the same bag read and decoded to (480, 640, 3) float32
  without the pipeline;
- ``outputs``: :func:`vinerow.io.replay.write_outputs` of the last run (frames.csv, Fig. 4.7 and
  replay.mcap with tf, the decimated clouds and the plane markers): seconds and the MCAP's size.

Peer, in the same run: Debian's ``rosbag.Bag.read_messages`` with
``sensor_msgs.point_cloud2.read_points`` (the usual rospy way to get x, y, z
out of a bag) on the ROS 1 bag, for ``--peer-frames`` frames; the ratio is
vinerow's read+decode rate over the peer's.  Skipped (and said so) when
Debian's rosbag is not installed.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from vinerow.io.bags import open_clouds, write_cloud_bag
from vinerow.io.replay import replay_bag, write_outputs

H, W = 480, 640


def realsense_messages(n: int, storage: str, seed: int = 0) -> list[tuple[float, Any]]:
    """rosbags PointCloud2 messages with the RealSense layout (x y z rgb, point_step 16)."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if storage == "ros1" else Stores.ROS2_HUMBLE)
    t = ts.types
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.linspace(-0.45, 0.45, W), np.linspace(-0.34, 0.34, H))
    fields = [t["sensor_msgs/msg/PointField"](name=nm, offset=4 * i, datatype=7, count=1)
              for i, nm in enumerate(("x", "y", "z", "rgb"))]
    out = []
    base = 1700000000.0
    for i in range(n):
        z = 0.6 + 0.05 * x + 0.02 * np.sin(8 * y + i / 10) + rng.normal(0, 0.002, x.shape)
        rec = np.empty((H, W, 4), dtype="<f4")
        rec[..., 0], rec[..., 1], rec[..., 2], rec[..., 3] = x * z / 0.6, y * z / 0.6, z, 1.0
        rec[rng.random((H, W)) < 0.05, :3] = np.nan
        stamp = base + i / 30.0
        sec = int(stamp)
        time_msg = t["builtin_interfaces/msg/Time"](sec=sec, nanosec=round((stamp - sec) * 1e9))
        hdr_kw: dict[str, Any] = {"stamp": time_msg, "frame_id": "LatCam_depth_optical_frame"}
        if storage == "ros1":
            hdr_kw["seq"] = i
        msg = t["sensor_msgs/msg/PointCloud2"](
            header=t["std_msgs/msg/Header"](**hdr_kw), height=H, width=W, fields=fields, is_bigendian=False,
            point_step=16, row_step=16 * W, data=rec.reshape(-1).view(np.uint8), is_dense=False)
        out.append((stamp, msg))
    return out


def read_decode_fps(bag: Path) -> tuple[float, int]:
    t0 = time.perf_counter()
    _, frames = open_clouds(bag)
    n = 0
    for f in frames:
        assert f.points is not None
        assert f.points.shape == (H, W, 3)
        n += 1
    return n / (time.perf_counter() - t0), n


def peer_fps(bag: Path, frames: int) -> float | None:
    try:
        import rosbag
        from sensor_msgs import point_cloud2
    except ImportError:
        return None
    t0 = time.perf_counter()
    n = 0
    with rosbag.Bag(str(bag)) as b:
        for _topic, msg, _t in b.read_messages():
            pts = np.array(list(point_cloud2.read_points(msg, field_names=("x", "y", "z"))), dtype=np.float32)
            assert pts.shape == (H * W, 3)
            n += 1
            if n >= frames:
                break
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--peer-frames", type=int, default=3)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="vinerow_bench_replay_"))
    print(f"{args.frames} frames of {W}x{H} (x y z rgb, point_step 16) per bag")
    print(f"{'bag':8} {'replay fps median':>17} {'best':>6} {'pipeline p50/p99 ms':>20} {'planes':>8} "
          f"{'rejected':>8} {'read+decode fps':>15} {'outputs s':>9} {'mcap MB':>7}")
    ros1_decode = None
    try:
        for storage, name in (("ros1", "b.bag"), ("sqlite3", "b_db3"), ("mcap", "b.mcap")):
            bag = write_cloud_bag(tmp / name, realsense_messages(args.frames, storage), storage=storage)  # type: ignore[arg-type]
            replay_bag(bag)  # warm: kernels loaded, page cache filled
            results = [replay_bag(bag) for _ in range(args.repeats)]
            runs = [r.summary() for r in results]
            fps = sorted(r["fps"] for r in runs)
            med, best = fps[len(fps) // 2], fps[-1]
            s = runs[-1]
            dec = max(read_decode_fps(bag)[0] for _ in range(args.repeats))
            t_out = time.perf_counter()
            outputs = write_outputs(results[-1], tmp / f"out_{storage}")
            t_out = time.perf_counter() - t_out
            print(f"{storage:8} {med:17.1f} {best:6.1f} {s['pipeline_ms_p50']:9.2f}/{s['pipeline_ms_p99']:<10.2f} "
                  f"{s['frames_with_plane']:>4}/{s['frames']:<3} {sum(s['rejected'].values()):8d} {dec:15.1f} "
                  f"{t_out:9.2f} {outputs.mcap.stat().st_size / 1e6:7.2f}"
                  f"   {'OK' if med >= 100 else 'BELOW'} (target >= 100 frames/s, median)")
            if storage == "ros1":
                ros1_decode = dec
                peer = peer_fps(bag, args.peer_frames)
                if peer is None:
                    print("peer: Debian rosbag / sensor_msgs not installed; no peer measured")
                else:
                    print(f"peer: rosbag.Bag + sensor_msgs.point_cloud2.read_points: {peer:.2f} frames/s "
                          f"(read+decode only); vinerow read+decode / peer = {ros1_decode / peer:.0f}x")
            shutil.rmtree(bag) if bag.is_dir() else bag.unlink()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
