"""The block plan: fields, validation (one line naming the field), the sides in visiting order, round trips."""

from __future__ import annotations

import math
from typing import Any

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from vinerow.control.plan import BlockPlan
from vinerow.errors import ConfigError

MINIMAL = {"version": 1, "rows": 4, "spacing_m": 2.5, "headland_m": 6.0}


def test_the_default_block_visits_every_face_alley_by_alley() -> None:
    sides = BlockPlan(rows=4, spacing_m=2.5, headland_m=6.0).sides(0.6)
    assert [s.name for s in sides] == ["row0.left", "row1.right", "row1.left", "row2.right", "row2.left",
                                       "row3.right", "row3.left", "row0.right"]
    assert [s.direction for s in sides] == [1, -1, 1, -1, 1, -1, 1, -1]
    # the first face 0.6 m to the robot's right, the alley 2.5 - 0.45 m wide, row 1 0.45 m thick
    assert sides[0].face_y_m == pytest.approx(-0.6)
    assert sides[1].face_y_m == pytest.approx(-0.6 + 2.05)
    assert sides[2].face_y_m == pytest.approx(-0.6 + 2.5)
    assert sides[7].face_y_m == pytest.approx(-0.6 - 0.45)


def test_a_block_on_the_cameras_side_ends_on_the_far_outer_face() -> None:
    sides = BlockPlan(rows=2, spacing_m=3.0, headland_m=6.0, block_side="right").sides(0.6)
    assert [s.name for s in sides] == ["row0.left", "row0.right", "row1.left", "row1.right"]
    assert [s.direction for s in sides] == [1, -1, 1, -1]
    assert sides[0].face_y_m == pytest.approx(-0.6)
    assert sides[1].face_y_m == pytest.approx(-0.6 - 0.45)
    assert sides[2].face_y_m == pytest.approx(-0.6 - 3.0)  # row 1 3 m further, its near face as row 0's


def test_a_left_camera_mirrors_the_block() -> None:
    right = BlockPlan(rows=3, spacing_m=2.5, headland_m=6.0).sides(0.6)
    left = BlockPlan(rows=3, spacing_m=2.5, headland_m=6.0, block_side="right", first_face="left").sides(0.6)
    assert [s.face_y_m for s in left] == pytest.approx([-s.face_y_m for s in right])
    assert [s.direction for s in left] == [s.direction for s in right]
    assert left[0].name == "row0.right"


def test_max_sides_visits_part_of_the_block() -> None:
    plan = BlockPlan(rows=4, spacing_m=2.5, headland_m=6.0, max_sides=3)
    assert len(plan.sides(0.6)) == 3
    with pytest.raises(ConfigError, match=r"plan\.max_sides"):
        BlockPlan(rows=1, spacing_m=2.5, headland_m=6.0, max_sides=3)


def test_from_dict_minimal_and_full() -> None:
    plan = BlockPlan.from_dict(MINIMAL)
    assert plan == BlockPlan(rows=4, spacing_m=2.5, headland_m=6.0)
    full = {**MINIMAL, "format": "vinerow-plan", "name": "north block", "block_side": "left", "first_face": "right",
            "turn_order": "alleys", "canopy_width_m": 0.5, "spacing_tolerance_m": 0.3, "row_length_m": 30,
            "row_length_uncertainty_m": 2.0, "end_uncertainty_m": 0.4, "max_sides": 8,
            "row_end_points": [[[0, -1], [30, -1]], [[0, 1.5], [30, 1.5]], [[0, 4], [30, 4]], [[0, 6.5], [30, 6.5]]]}
    p = BlockPlan.from_dict(full)
    assert p.row_length_m == 30.0
    assert p.row_end_points is not None
    assert p.row_end_points[1] == ((0.0, 1.5), (30.0, 1.5))
    assert BlockPlan.from_dict(p.to_dict()) == p


@settings(max_examples=50, derandomize=True, deadline=None)
@given(st.integers(1, 20), st.floats(1.0, 4.0), st.floats(2.0, 10.0), st.floats(0.1, 0.9),
       st.sampled_from(["left", "right"]))
def test_to_dict_round_trips(rows: int, spacing: float, headland: float, width: float, side: str) -> None:
    assume(width < spacing)
    plan = BlockPlan(rows=rows, spacing_m=spacing, headland_m=headland, canopy_width_m=width, block_side=side)
    assert BlockPlan.from_dict(plan.to_dict()) == plan
    assert len(plan.sides(0.6)) == 2 * rows


@pytest.mark.parametrize(("change", "field"), [
    ({"rows": 0}, "plan.rows"),
    ({"rows": 2.5}, "plan.rows"),
    ({"rows": True}, "plan.rows"),
    ({"spacing_m": -2.5}, "plan.spacing_m"),
    ({"spacing_m": "2.5"}, "plan.spacing_m"),
    ({"headland_m": 0}, "plan.headland_m"),
    ({"headland_m": math.inf}, "plan.headland_m"),
    ({"block_side": "up"}, "plan.block_side"),
    ({"first_face": "front"}, "plan.first_face"),
    ({"turn_order": "random"}, "plan.turn_order"),
    ({"canopy_width_m": 3.0}, "plan.canopy_width_m"),
    ({"spacing_tolerance_m": 2.0}, "plan.spacing_tolerance_m"),
    ({"row_length_m": -1}, "plan.row_length_m"),
    ({"row_length_uncertainty_m": -1}, "plan.row_length_uncertainty_m"),
    ({"end_uncertainty_m": math.nan}, "plan.end_uncertainty_m"),
    ({"row_end_points": [[[0, 0], [30, 0]]]}, "plan.row_end_points"),
    ({"row_end_points": "here"}, "plan.row_end_points"),
    ({"row_end_points": [[[0, 0], [30, 0]]] * 3 + [[[0, 0], [0.5, 0]]]}, "plan.row_end_points[3]"),
    ({"row_end_points": [[[0, 0], [30, 0]]] * 3 + [[[0, 0], [30]]]}, "plan.row_end_points[3][1]"),
    ({"row_end_points": [[[0, 0], [30, 0]]] * 3 + [[[0, "a"], [30, 0]]]}, "plan.row_end_points[3][0]"),
    ({"max_sides": 0}, "plan.max_sides"),
    ({"name": 5}, "plan.name"),
    ({"version": 2}, "plan.version"),
    ({"version": True}, "plan.version"),
    ({"format": "vinerow-world"}, "plan.format"),
    ({"spacing": 2.5}, "'spacing'"),
])
def test_every_bad_field_is_one_line_naming_it(change: dict[str, Any], field: str) -> None:
    data = {**MINIMAL, **change}
    with pytest.raises(ConfigError) as err:
        BlockPlan.from_dict(data)
    assert field in str(err.value)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("missing", ["version", "rows", "spacing_m", "headland_m"])
def test_required_fields(missing: str) -> None:
    data = {k: v for k, v in MINIMAL.items() if k != missing}
    with pytest.raises(ConfigError, match=f"plan.{missing} is required"):
        BlockPlan.from_dict(data)


def test_a_plan_must_be_a_mapping() -> None:
    with pytest.raises(ConfigError, match="mapping"):
        BlockPlan.from_dict([1, 2])
    with pytest.raises(ConfigError, match="distance_m"):
        BlockPlan(rows=1, spacing_m=2.5, headland_m=6.0).sides(0.0)
