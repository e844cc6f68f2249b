"""Row anchoring: the map-from-odometry correction pulled towards the camera's view of a mapped face line."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.control.rows import RowSide
from vinerow.errors import ConfigError
from vinerow.estimation.localisation import RowAnchoring
from vinerow.records import Pose2D, RowEstimate

SIDE = RowSide((0.0, 0.0), (20.0, 0.0), "right", 0.6)  # face along +x, the robot drives 0.6 m to its left


def _est(distance_m: float, heading_deg: float, measured: bool = True) -> RowEstimate:
    return RowEstimate(stamp_s=0.0, distance_m=distance_m, heading_deg=heading_deg, measured=measured)


def test_starts_as_the_identity_and_ignores_what_is_not_a_measurement() -> None:
    a = RowAnchoring(10.0)
    p = Pose2D(1.0, 2.0, 0.3)
    assert a.to_map(p) == p
    a.observe(Pose2D(1.0, 0.7, 0.0), SIDE, None, 0.1)
    a.observe(Pose2D(1.0, 0.7, 0.0), SIDE, _est(0.6, 2.0, measured=False), 0.1)
    a.observe(Pose2D(1.0, 0.7, 0.0), SIDE, _est(0.6, 2.0), 0.0)  # did not move
    RowAnchoring(None).observe(Pose2D(1.0, 0.7, 0.0), SIDE, _est(0.6, 2.0), 0.1)  # anchoring off
    assert a.correction == Pose2D(0.0, 0.0, 0.0)


def test_a_full_blend_puts_the_robot_where_the_camera_says() -> None:
    """Odometry says 0.7 m from the face and yaw 0, the camera 0.6 m and 2 deg: after length_m, the map agrees."""
    a = RowAnchoring(1.0)
    pose = Pose2D(5.0, 0.7, 0.0)
    a.observe(pose, SIDE, _est(0.6, 2.0), 1.0)  # alpha = 1
    m = a.to_map(pose)
    assert m.x_m == pytest.approx(5.0)  # the rotation turns about the robot: no move along the row
    assert m.y_m == pytest.approx(0.6)
    assert m.yaw_rad == pytest.approx(math.radians(2.0))
    assert a.correction.yaw_rad == pytest.approx(math.radians(2.0))


def test_a_partial_blend_moves_by_alpha() -> None:
    a = RowAnchoring(10.0)
    pose = Pose2D(5.0, 0.7, 0.0)
    a.observe(pose, SIDE, _est(0.6, 0.0), 1.0)  # alpha = 0.1
    assert a.to_map(pose).y_m == pytest.approx(0.69)
    a.reset()
    assert a.correction == Pose2D(0.0, 0.0, 0.0)


@settings(max_examples=50, derandomize=True, deadline=None)
@given(x=st.floats(-50, 50), y=st.floats(-50, 50), yaw=st.floats(-3.0, 3.0), moved=st.floats(0.01, 5.0))
def test_the_correction_is_rigid(x: float, y: float, yaw: float, moved: float) -> None:
    """Two odometry poses keep their distance in the map (a rotation and a translation only)."""
    a = RowAnchoring(2.0)
    a.observe(Pose2D(x, y, yaw), SIDE, _est(0.55, 3.0), moved)
    p, q = Pose2D(0.0, 0.0, 0.0), Pose2D(3.0, 4.0, 0.0)
    mp, mq = a.to_map(p), a.to_map(q)
    assert math.hypot(mq.x_m - mp.x_m, mq.y_m - mp.y_m) == pytest.approx(5.0)
    assert np.isfinite([mp.x_m, mp.y_m, mp.yaw_rad]).all()


def test_bad_length_is_refused() -> None:
    with pytest.raises(ConfigError):
        RowAnchoring(0.0)
