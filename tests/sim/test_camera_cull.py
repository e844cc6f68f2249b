"""The compiled culling of the ray-casting tables keeps exactly the rows the numpy formulation keeps."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.sim.camera import CropHint, DepthCamera, cull, world_segments
from vinerow.sim.world import World, block_spec

WORLD = World.from_spec(block_spec(seed=3, curvature_m=1.0))
CAMERA = DepthCamera(crop=CropHint())


def _numpy_cull(segs: np.ndarray, circles: np.ndarray, px: float, py: float, reach_m: float, axis_x: float,
                axis_y: float, half_width: float) -> tuple[np.ndarray, np.ndarray]:
    """The reference: the same tests as whole-array numpy expressions."""
    ax, ay, bx, by = segs[:, 0] - px, segs[:, 1] - py, segs[:, 2] - px, segs[:, 3] - py
    da = ax * axis_x + ay * axis_y
    db = bx * axis_x + by * axis_y
    la = -ax * axis_y + ay * axis_x
    lb = -bx * axis_y + by * axis_x
    ex, ey = bx - ax, by - ay
    u = np.clip(-(ax * ex + ay * ey) / np.maximum(ex * ex + ey * ey, 1e-18), 0.0, 1.0)
    near = np.hypot(ax + u * ex, ay + u * ey) < reach_m + 0.05
    front = (da > 0) | (db > 0)
    outside = ((la > half_width * np.maximum(da, 0) + 0.3) & (lb > half_width * np.maximum(db, 0) + 0.3)) | (
        (la < -half_width * np.maximum(da, 0) - 0.3) & (lb < -half_width * np.maximum(db, 0) - 0.3))
    cx, cy = circles[:, 0] - px, circles[:, 1] - py
    keep = (np.hypot(cx, cy) < reach_m + circles[:, 2]) & (cx * axis_x + cy * axis_y > -circles[:, 2])
    return segs[near & front & ~outside], circles[keep]


@settings(max_examples=300, deadline=None)
@given(st.floats(-8.0, 38.0), st.floats(-8.0, 14.0), st.floats(-math.pi, math.pi), st.sampled_from([1.38, 13.8]))
def test_compiled_cull_keeps_the_numpy_rows(x: float, y: float, yaw: float, reach: float) -> None:
    segs, circles = world_segments(WORLD)
    c, s = math.cos(yaw), math.sin(yaw)
    ax = c * CAMERA._axis[0] - s * CAMERA._axis[1]
    ay = s * CAMERA._axis[0] + c * CAMERA._axis[1]
    got = cull(segs, circles, x, y, reach, ax, ay, CAMERA._half_width)
    want = _numpy_cull(segs, circles, x, y, reach, ax, ay, CAMERA._half_width)
    assert np.array_equal(got[0], want[0])
    assert np.array_equal(got[1], want[1])


def test_cull_of_empty_tables() -> None:
    segs, circles = cull(np.zeros((0, 15)), np.zeros((0, 5)), 0.0, 0.0, 1.0, 1.0, 0.0, 1.0)
    assert segs.shape == (0, 15)
    assert circles.shape == (0, 5)
