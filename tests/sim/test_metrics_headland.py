"""Issue-14 block metrics: the footprint's headland excursion and each side's entry error, on known geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.errors import InputError
from vinerow.records import Pose2D
from vinerow.sim.loop import LoopConfig, footprint_points
from vinerow.sim.metrics import headland_excursion_m, row_side_metrics
from vinerow.sim.world import CanopySpec, World, block_spec

FOOT = (1.01, 0.66)
HL, HW = 0.505, 0.33
ROWS = [np.array([[0.0, 0.0], [30.0, 0.0]]), np.array([[0.0, 2.5], [30.0, 2.5]])]
D = 0.6


def _exc(rows: list[np.ndarray], x: float, y: float, yaw: float, headland_m: float = 4.0) -> float:
    return headland_excursion_m(rows, headland_m, np.array([x]), np.array([y]), np.array([yaw]), FOOT)


def test_inside_the_headland_is_zero() -> None:
    assert _exc(ROWS, 34.0 - HL, 1.25, 0.0) == 0.0  # the nose exactly on the edge
    assert _exc(ROWS, 15.0, 1.25, 0.0) == 0.0
    assert _exc(ROWS, -4.0 + HL, 1.25, math.pi) == 0.0


@pytest.mark.parametrize(("x", "y", "yaw", "expected"), [
    (35.0, 1.25, 0.0, 35.0 + HL - 34.0),  # nose first at the far end
    (35.0, 1.25, math.pi, 35.0 + HL - 34.0),  # backwards: the tail
    (34.0, 1.25, math.pi / 2, HW),  # across the rows: half the width
    (34.0, 1.25, math.pi / 4, (HL + HW) / math.sqrt(2)),  # a corner
    (-5.0, 1.25, math.pi, 5.0 + HL - 4.0),  # the near end
])
def test_known_excursions(x: float, y: float, yaw: float, expected: float) -> None:
    assert _exc(ROWS, x, y, yaw) == pytest.approx(expected, abs=1e-12)


def test_the_edge_is_beyond_the_farthest_row_end_and_row_direction_does_not_matter() -> None:
    staggered = [ROWS[0], np.array([[32.0, 2.5], [1.0, 2.5]])]  # drawn the other way round, ending 2 m farther
    assert _exc(staggered, 36.0 - HL, 1.25, 0.0) == 0.0
    assert _exc(staggered, 37.0, 1.25, 0.0) == pytest.approx(1.0 + HL)
    assert _exc(staggered, -5.0, 1.25, 0.0) == pytest.approx(1.0 + HL)  # row 0 starts at 0: edge at -4


def test_the_largest_over_the_run() -> None:
    x = np.array([10.0, 33.0, 34.2, 33.0])
    got = headland_excursion_m(ROWS, 4.0, x, np.full(4, 1.25), np.zeros(4), FOOT)
    assert got == pytest.approx(0.2 + HL)


@settings(max_examples=60, deadline=None)
@given(st.floats(-math.pi, math.pi), st.floats(-500, 500), st.floats(-500, 500), st.floats(-40, 40),
       st.floats(-5, 8), st.floats(-math.pi, math.pi))
def test_matches_the_footprint_outline_and_is_invariant_to_moving_the_block(
        theta: float, ox: float, oy: float, x: float, y: float, yaw: float) -> None:
    c, s = math.cos(theta), math.sin(theta)

    def move(p: np.ndarray) -> np.ndarray:
        return np.column_stack([ox + c * p[:, 0] - s * p[:, 1], oy + s * p[:, 0] + c * p[:, 1]])

    base = _exc(ROWS, x, y, yaw)
    corners = footprint_points(Pose2D(x, y, yaw), *FOOT, per_side=2)
    expected = max(0.0, float(np.max(corners[:, 0])) - 34.0, float(np.max(-corners[:, 0])) - 4.0)
    assert base == pytest.approx(expected, abs=1e-9)
    p = move(np.array([[x, y]]))[0]
    assert _exc([move(r) for r in ROWS], float(p[0]), float(p[1]), yaw + theta) == pytest.approx(base, abs=1e-6)


def test_bad_input_is_refused() -> None:
    one = np.zeros(1)
    with pytest.raises(InputError, match="same length"):
        headland_excursion_m(ROWS, 4.0, np.zeros(2), one, one, FOOT)
    with pytest.raises(InputError, match="finite"):
        headland_excursion_m(ROWS, 4.0, np.array([math.nan]), one, one, FOOT)
    with pytest.raises(InputError, match="headland_m"):
        headland_excursion_m(ROWS, -1.0, one, one, one, FOOT)
    with pytest.raises(InputError, match="footprint_m"):
        headland_excursion_m(ROWS, 4.0, one, one, one, (0.0, 0.66))
    with pytest.raises(InputError, match="centreline"):
        headland_excursion_m([np.zeros((1, 2))], 4.0, one, one, one, FOOT)
    assert headland_excursion_m(ROWS, 4.0, np.zeros(0), np.zeros(0), np.zeros(0), FOOT) == 0.0


def test_the_default_footprint_is_the_collision_checks() -> None:
    assert LoopConfig().footprint_m == pytest.approx(FOOT)


# --- entry error ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def world() -> World:
    # row 0's left face on y = +0.2 (outward +y), driven forwards from x = 0 to 10
    return World.from_spec(block_spec(seed=0, rows=2, length_m=10.0, canopy=CanopySpec(thickness_m=(0.4, 0.4))))


def _entry(world: World, x: np.ndarray, off: np.ndarray, phase: list[str] | None = None) -> float:
    n = len(x)
    out, _, _ = row_side_metrics([world.face(0, "left")], [True], D, np.arange(n) * 0.1, x, 0.2 + D + off,
                                 np.zeros(n), [0] * n, phase or ["follow"] * n)
    return float(out[0]["entry_error_m"])


def test_entry_error_is_the_signed_error_where_the_robot_comes_beside_the_face(world: World) -> None:
    x = np.linspace(-2.0, 10.0, 481)
    off = np.where(x < 0.0, 0.3, 0.07)  # before the face's start the error does not count
    off[x > 0.5] = -0.02
    assert _entry(world, x, off) == pytest.approx(0.07, abs=1e-9)
    assert _entry(world, x, -off) == pytest.approx(-0.07, abs=1e-9)


def test_entry_error_skips_the_turn_and_is_nan_without_the_side(world: World) -> None:
    x = np.linspace(0.0, 10.0, 401)
    off = np.where(x < 1.0, 0.2, 0.01)
    phase = ["turn" if xi < 1.0 else "follow" for xi in x]
    assert _entry(world, x, off, phase) == pytest.approx(0.01, abs=1e-9)
    assert math.isnan(_entry(world, x, off, ["turn"] * len(x)))


# --- in a block run ------------------------------------------------------------------------------


def test_a_block_run_reports_the_headland_excursion_and_each_sides_entry_error() -> None:
    from vinerow.sim.camera import CameraConfig
    from vinerow.sim.scenarios import run_scenario

    w = World.from_spec(block_spec(seed=5, rows=2, length_m=6.0))
    res = run_scenario("block", world=w, max_time_s=100.0, camera=CameraConfig(width_px=320, height_px=240))
    m = res.metrics
    expected = headland_excursion_m(w.centerlines, w.spec.headland_m, res.x, res.y, res.yaw, LoopConfig().footprint_m)
    assert m["headland_excursion_m"] == expected
    # the plan-only mission (issue 14) has no row length here, so its first row end is found from the canopy and
    # the 2wd bulb turn starts further out: it leaves this 6 m headland by about 1.3 m (the headland-aware turn
    # planner, control.turns, is not wired into the mission yet); the metric must see it
    assert m["headland_excursion_m"] > 0.0
    first, second = m["row_sides"][:2]
    assert abs(first["entry_error_m"]) < 0.02  # the run starts on the first side's line
    assert math.isfinite(second["entry_error_m"])  # reached after the turn
    assert abs(second["entry_error_m"]) <= second["entry_lateral_error_m"] + 1e-12
