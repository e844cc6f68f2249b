"""Replay of recorded bags through the pipeline: frames, outputs (CSV, Fig. 4.7, MCAP), damaged bags."""

from __future__ import annotations

import csv
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from vinerow.errors import BagError
from vinerow.io.bags import write_cloud_bag
from vinerow.io.replay import (
    CSV_COLUMNS,
    TOPIC_CLOUD,
    TOPIC_CMD_VEL,
    TOPIC_DECISION,
    TOPIC_MARKER,
    TOPIC_PLANE,
    TOPIC_POINT,
    TOPIC_ROW,
    TOPIC_TF_STATIC,
    replay_bag,
    write_outputs,
)
from vinerow.pipeline import FrameResult
from vinerow.records import Decision, Plane, VelocityCommand

SLOPE, D0 = 0.1, 0.6


def wall_cloud(rng: np.random.Generator, h: int = 60, w: int = 80) -> np.ndarray:
    x, y = np.meshgrid(np.linspace(-0.35, 0.35, w), np.linspace(-0.5, 0.25, h))
    z = D0 + SLOPE * x + rng.normal(0.0, 0.001, x.shape)
    return np.stack([x, y, z], axis=-1).astype(np.float32)


def frames(n: int, seed: int = 3, t0: float = 1700000000.0) -> list[tuple[float, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [(t0 + i / 30.0, wall_cloud(rng)) for i in range(n)]


def far_cloud() -> np.ndarray:
    """Every point beyond the thesis crop box (z > 1 m): no plane."""
    rng = np.random.default_rng(0)
    return (rng.normal(size=(60, 80, 3)) * 0.1 + np.array([0, 0, 3.0])).astype(np.float32)


class FakePipeline:
    """Records what replay feeds it; answers with a fixed plane."""

    def __init__(self) -> None:
        self.calls: list[tuple[tuple[int, ...], float]] = []

    def process_cloud(self, points: np.ndarray, stamp_s: float) -> FrameResult:
        self.calls.append((points.shape, stamp_s))
        plane = Plane(np.array([0.0, 0.0, -1.0]), 0.6, 100, 120, 0.001)
        return FrameResult(stamp_s, plane, None, None, VelocityCommand(0.2), Decision.GO_STRAIGHT, "",
                           "no wall measurement")


def test_replay_feeds_every_readable_frame_in_bag_order(tmp_path: Path) -> None:
    fr = frames(6)
    bag = write_cloud_bag(tmp_path / "r.bag", fr)
    fake = FakePipeline()
    seen: list[int] = []
    result = replay_bag(bag, pipeline=fake, progress=lambda f: seen.append(f.index))
    assert [s for _, s in fake.calls] == pytest.approx([t for t, _ in fr])
    assert all(shape == (60, 80, 3) for shape, _ in fake.calls)
    assert seen == list(range(6))
    s = result.summary()
    assert (s["frames"], s["frames_with_plane"], s["skipped"]) == (6, 6, 0)
    assert s["per_frame"][0] == {"stamp": pytest.approx(fr[0][0]), "normal": [0.0, 0.0, -1.0], "offset": 0.6,
                                 "inliers": 100}
    assert s["fps"] > 0


def test_a_frame_without_wall_or_estimate_has_nan_values_and_its_error_as_reason(tmp_path: Path) -> None:
    result = replay_bag(write_cloud_bag(tmp_path / "r.bag", frames(1)), pipeline=FakePipeline())
    f = result.frames[0]
    assert math.isnan(f.distance_raw_m)
    assert math.isnan(f.nx)
    assert math.isnan(f.distance_filtered_m)
    assert not f.measured
    assert f.point_base is None
    assert (f.decision, f.vx_mps, f.wz_radps) == ("goStraight", 0.2, 0.0)
    assert f.reason == "no wall measurement"


@pytest.mark.parametrize("name", ["run.bag", "run_db3", "run.mcap"])
def test_replay_real_pipeline_finds_the_known_wall(tmp_path: Path, name: str) -> None:
    fr = [*frames(10), (1700000000.0 + 10 / 30.0, far_cloud())]
    bag = write_cloud_bag(tmp_path / name, fr)
    result = replay_bag(bag, seed=1)
    s = result.summary()
    assert s["frames"] == 11
    assert s["frames_with_plane"] == 10
    last = s["per_frame"][-1]
    assert last == {"stamp": pytest.approx(fr[-1][0]), "normal": None, "offset": None, "inliers": None}
    norm = math.hypot(SLOPE, 1.0)
    for pf in s["per_frame"][:10]:
        np.testing.assert_allclose(pf["normal"], [SLOPE / norm, 0.0, -1.0 / norm], atol=2e-3)
        assert pf["offset"] == pytest.approx(D0 / norm, abs=2e-3)
        assert pf["inliers"] > 0.9 * 60 * 80
    # the wall in base_link: the default mount looks right from 0.29 m off the centre line
    f0 = result.frames[0]
    assert f0.distance_raw_m == pytest.approx(D0 / norm + 0.29, abs=0.02)
    assert math.isfinite(f0.distance_filtered_m)
    assert f0.decision
    assert not math.isfinite(result.frames[-1].distance_raw_m)


def test_outputs_csv_plot_and_mcap(tmp_path: Path) -> None:
    bag = write_cloud_bag(tmp_path / "r.bag", [*frames(8), (1700000001.0, far_cloud())])
    result = replay_bag(bag)
    out = write_outputs(result, tmp_path / "out")
    rows = list(csv.DictReader(out.csv.open()))
    assert tuple(rows[0].keys()) == CSV_COLUMNS
    assert len(rows) == 9
    assert float(rows[0]["distance_raw_m"]) == pytest.approx(result.frames[0].distance_raw_m, abs=1e-6)
    assert rows[0]["decision"] == result.frames[0].decision
    assert rows[-1]["distance_raw_m"] == ""
    assert out.plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the MCAP is a plain ROS 2 mcap file with embedded definitions (what Foxglove reads)
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    assert out.mcap.read_bytes()[:8] == b"\x89MCAP0\r\n"
    with Reader(out.mcap) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        # clouds at most 5 per second of bag time: frames 0 and 6 (0.2 s) and the last one (1 s)
        assert counts == {TOPIC_PLANE: 8, TOPIC_ROW: 9, TOPIC_DECISION: 9, TOPIC_CMD_VEL: 9, TOPIC_POINT: 8,
                          TOPIC_TF_STATIC: 1, TOPIC_CLOUD: 3, TOPIC_MARKER: 9}
        defs = {c.topic: c.msgdef.data for c in r.connections}
        assert "float64[] normal_vector" in defs[TOPIC_PLANE]
        from rosbags.typesys import get_types_from_msg

        ts = get_typestore(Stores.ROS2_HUMBLE)
        for c in r.connections:
            ts.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        plane_msgs = [ts.deserialize_cdr(raw, c.msgtype) for c, _, raw in r.messages() if c.topic == TOPIC_PLANE]
        dec = [ts.deserialize_cdr(raw, c.msgtype).data for c, _, raw in r.messages() if c.topic == TOPIC_DECISION]
        rows = [ts.deserialize_cdr(raw, c.msgtype) for c, _, raw in r.messages() if c.topic == TOPIC_ROW]
    p0 = result.frames[0].plane
    assert p0 is not None
    np.testing.assert_allclose(plane_msgs[0].normal_vector, p0.normal)  # towards the camera, as Plane
    assert plane_msgs[0].distance == pytest.approx(p0.offset_m)
    assert dec == [f.decision for f in result.frames]
    for row in rows:  # REP 103 radians beside the thesis's degrees
        assert row.heading_filtered_rad == pytest.approx(math.radians(row.heading_filtered_deg))
        assert math.isnan(row.heading_raw_rad) == math.isnan(row.heading_raw_deg)


def test_damaged_bag_replays_the_readable_frames(tmp_path: Path) -> None:
    bag = write_cloud_bag(tmp_path / "r.bag", frames(12))
    cut = tmp_path / "cut.bag"
    data = bag.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    result = replay_bag(cut, pipeline=FakePipeline())
    assert 4 <= len(result.frames) <= 7
    assert result.report.salvaged
    # size change: counted as skipped, the rest processed
    mixed = [*frames(3), (1700000002.0, wall_cloud(np.random.default_rng(1), 30, 40)), *frames(2, t0=1700000003.0)]
    result = replay_bag(write_cloud_bag(tmp_path / "m.mcap", mixed), pipeline=FakePipeline())
    assert len(result.frames) == 5
    assert result.report.skipped == 1
    assert [f.index for f in result.frames] == [0, 1, 2, 4, 5]


def test_bag_without_readable_frames_is_an_error(tmp_path: Path) -> None:
    bag = write_cloud_bag(tmp_path / "e.bag", [], extra={})
    with pytest.raises(BagError):
        replay_bag(bag, pipeline=FakePipeline())


def test_prefetch_keeps_order_passes_errors_and_stops_early() -> None:
    import threading

    from vinerow.io.replay import prefetch

    assert list(prefetch(range(100), depth=3)) == list(range(100))

    def broken() -> Iterator[int]:
        yield 1
        raise BagError("boom")

    got: list[int] = []
    with pytest.raises(BagError, match="boom"):
        got.extend(prefetch(broken()))
    assert got == [1]
    before = threading.active_count()
    for v in prefetch(iter(range(10**9))):
        if v == 5:
            break
    assert threading.active_count() <= before


def test_outputs_into_an_impossible_folder_is_an_input_error(tmp_path: Path) -> None:
    from vinerow.errors import InputError

    bag = write_cloud_bag(tmp_path / "r.bag", frames(3))
    result = replay_bag(bag)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(InputError, match=r"output folder .* cannot write there"):
        write_outputs(result, blocker / "sub")
