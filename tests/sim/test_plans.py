"""The plan the simulator derives from a world (what a user would write) and the true faces of a plan's sides."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from vinerow.control.plan import BlockPlan
from vinerow.errors import InvalidWorld
from vinerow.records import Pose2D
from vinerow.sim.scenarios import block_faces, scenario_plan
from vinerow.sim.scenarios.plans import face_forward, plan_from_world
from vinerow.sim.world import FollowSpec, World, block_spec


def test_the_block_gives_the_plan_a_user_would_write() -> None:
    world = World.from_spec(block_spec(seed=0))
    plan = scenario_plan(world)
    assert (plan.rows, plan.spacing_m, plan.headland_m, plan.block_side) == (4, 2.5, 6.0, "left")
    assert plan.row_length_m is None
    assert plan.row_end_points is None
    assert "derived" in plan.name


def test_spacing_is_rounded_to_a_tenth() -> None:
    world = World.from_spec(block_spec(seed=0, rows=3, spacing_m=2.37, length_m=10.0))
    assert scenario_plan(world).spacing_m == 2.4


def test_the_faces_of_the_plans_sides() -> None:
    world = World.from_spec(block_spec(seed=1, rows=3, length_m=10.0))
    faces = block_faces(world)
    assert [f.name for f in faces] == ["row0.left", "row1.right", "row1.left", "row2.right", "row2.left",
                                       "row0.right"]
    start = world.start_pose(along_m=0.0)
    assert [face_forward(f, start, s.direction) for f, s in zip(faces, scenario_plan(world).sides(0.6),
                                                                 strict=True)] == [True, False] * 3


def test_a_block_on_the_right_of_the_start_row() -> None:
    """Start on row 2's (outer) left face driving +x: rows 1 and 0 lie to the robot's right."""
    spec = replace(block_spec(seed=2, rows=3, length_m=10.0), follow=FollowSpec(row=2, face="left"))
    world = World.from_spec(spec)
    start = world.start_pose(along_m=0.0)
    assert math.cos(start.yaw_rad) > 0.99
    plan = plan_from_world(world, start)
    assert (plan.rows, plan.block_side) == (3, "right")
    assert [f.name for f in block_faces(world, plan)] == ["row2.left", "row2.right", "row1.left", "row1.right",
                                                          "row0.left", "row0.right"]


def test_a_given_plan_meets_the_faces_it_names() -> None:
    world = World.from_spec(block_spec(seed=0, rows=4, length_m=10.0))
    part = BlockPlan(rows=4, spacing_m=2.5, headland_m=6.0, max_sides=3)
    assert [f.name for f in block_faces(world, part)] == ["row0.left", "row1.right", "row1.left"]

    inner = World.from_spec(replace(world.spec, follow=FollowSpec(row=1, face="left")))
    with pytest.raises(InvalidWorld, match="edge of the block"):
        plan_from_world(inner, Pose2D(0.0, 3.0, 0.0))
