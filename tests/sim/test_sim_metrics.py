"""Ground-truth errors against a face polyline and the metrics helpers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.sim.metrics import (
    count_changes,
    face_errors,
    path_length_m,
    row_side_metrics,
    summarize_errors,
    time_per_label,
)
from vinerow.sim.world import CanopySpec, World, block_spec

FLAT = CanopySpec(thickness_m=(0.4, 0.4))


@pytest.fixture(scope="module")
def world() -> World:
    return World.from_spec(block_spec(seed=0, rows=2, length_m=10.0, canopy=FLAT))


@settings(max_examples=60, deadline=None, derandomize=True)
@given(x=st.floats(0.5, 9.5), off=st.floats(-0.15, 2.0), yaw=st.floats(-1.0, 1.0))
def test_straight_face_known_answers(world: World, x: float, off: float, yaw: float) -> None:
    face = world.face(0, "left")  # the line y = 0.2, outward +y
    e = face_errors(face, np.array([x]), np.array([0.2 + off]), np.array([yaw]), 0.6, forward=True)
    assert e.lateral_m[0] == pytest.approx(off - 0.6, abs=1e-9)
    assert e.heading_rad[0] == pytest.approx(yaw, abs=1e-9)
    assert e.along_m[0] == pytest.approx(x, abs=1e-9)
    assert e.inside[0]
    back = world.face(0, "right")  # y = -0.2, outward -y, driven from x = 10 to 0
    e2 = face_errors(back, np.array([x]), np.array([-0.2 - off]), np.array([math.pi + yaw]), 0.6, forward=False)
    assert e2.lateral_m[0] == pytest.approx(off - 0.6, abs=1e-9)
    assert e2.heading_rad[0] == pytest.approx(yaw, abs=1e-9)


def test_past_the_row_end_is_not_inside(world: World) -> None:
    face = world.face(0, "left")
    e = face_errors(face, np.array([-1.0, 5.0, 11.0]), np.array([0.8, 0.8, 0.8]), np.zeros(3), 0.6)
    assert e.inside.tolist() == [False, True, False]


def test_curved_face_distance_is_perpendicular() -> None:
    w = World.from_spec(block_spec(seed=1, rows=1, length_m=20.0, curvature_m=2.0, canopy=FLAT))
    face = w.face(0, "left")
    i = len(face.xy) // 3
    p = face.xy[i] + 0.6 * face.outward[i]
    e = face_errors(face, p[:1], p[1:], np.array([0.0]), 0.6)
    assert abs(e.lateral_m[0]) < 2e-3


def test_summaries() -> None:
    s = summarize_errors(np.array([0.01, -0.03, 0.02, 0.0]), np.radians([1.0, -1.0, 1.0, -1.0]))
    assert s["lateral_error_rms_m"] == pytest.approx(math.sqrt((1 + 9 + 4) / 4) / 100)
    assert s["lateral_error_max_m"] == pytest.approx(0.03)
    assert s["heading_error_rms_deg"] == pytest.approx(1.0)
    assert math.isnan(summarize_errors(np.zeros(0), np.zeros(0))["lateral_error_rms_m"])
    assert count_changes(["2wd", "2wd", "side", "2wd"]) == 2
    assert time_per_label(np.array([0.0, 1.0, 3.0, 4.0]), ["a", "b", "a", "b"]) == {"a": 2.0, "b": 2.0}
    assert path_length_m(np.array([0.0, 3.0]), np.array([0.0, 4.0])) == pytest.approx(5.0)


def test_row_side_coverage(world: World) -> None:
    face = world.face(0, "left")
    x = np.linspace(0.0, 10.0, 201)
    y = np.full_like(x, 0.8)
    y[x > 5.0] = 0.95  # 15 cm off for the second half: not covered
    t = np.arange(len(x)) * 0.1
    out, lat, _ = row_side_metrics([face], [True], 0.6, t, x, y, np.zeros_like(x), [0] * len(x), ["follow"] * len(x))
    assert out[0]["coverage"] == pytest.approx(0.5, abs=0.02)
    assert out[0]["time_s"] == pytest.approx(20.0, abs=0.11)
    assert len(lat) == len(x)  # one value per frame
    assert np.isfinite(lat).all()  # every sample is next to the face
    none, _, _ = row_side_metrics([face], [True], 0.6, t, x, y, np.zeros_like(x), [None] * len(x),
                                  ["turn"] * len(x))
    assert none[0]["coverage"] == 0.0


def test_filter_errors_find_the_lag() -> None:
    from vinerow.sim.metrics import filter_errors

    t = np.arange(0.0, 20.0, 1 / 30)
    truth = 0.6 + 0.05 * np.sin(2 * np.pi * t / 5.0)
    lagged = 0.6 + 0.05 * np.sin(2 * np.pi * (t - 0.5) / 5.0)
    measured = truth + 0.01
    out = filter_errors(t, measured, lagged, np.zeros_like(t), truth, np.zeros_like(t), np.ones_like(t, dtype=bool))
    assert out["filter_lag_s"] == pytest.approx(0.5, abs=1 / 30 + 1e-9)
    assert out["measured_distance_error_rms_m"] == pytest.approx(0.01)
    assert out["filtered_distance_error_rms_m"] > 0.01
