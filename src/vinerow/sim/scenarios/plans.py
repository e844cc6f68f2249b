"""Block plans from a simulated world: what a user would write about it, and the true faces a plan's sides meet.

The mission never sees the world (``control.rows``); without a plan file the
simulator writes the plan a user would: the number of rows, the nominal
spacing rounded to 0.1 m, the headland width, which way the block goes from
the start row, and no end points nor row length (:func:`plan_from_world`).
:func:`plan_faces` is the simulator's side only: which true face each planned
side is, for the metrics.
"""

from __future__ import annotations

import math

import numpy as np

from vinerow.control.plan import BlockPlan
from vinerow.errors import InvalidWorld
from vinerow.records import Pose2D, WallSide
from vinerow.sim.world import Face, World

SPACING_ROUNDING_M = 0.1  # a user's tape measure: the nominal spacing to 0.1 m


def _row_y(world: World, start: Pose2D) -> list[float]:
    """Each row's trellis line across the start pose's heading (its y in the plan frame), at its nearest point."""
    c, s = math.cos(start.yaw_rad), math.sin(start.yaw_rad)
    out = []
    for cl in world.centerlines:
        dx, dy = cl[:, 0] - start.x_m, cl[:, 1] - start.y_m
        along, across = c * dx + s * dy, -s * dx + c * dy
        out.append(float(across[int(np.argmin(np.abs(along)))]))
    return out


def plan_from_world(world: World, start: Pose2D) -> BlockPlan:
    """The plan a user would write for ``world``, the robot at ``start`` (the entry of the followed face).

    Rows: every row of the world, counted from the followed one (the rows on
    the far side of it, towards which the block extends).  Spacing: the mean
    distance between neighbouring trellis lines at the start, rounded to
    0.1 m.  Headland: the world's.  No row length, no end points.
    """
    follow = world.spec.follow
    ys = _row_y(world, start)
    me = follow.row
    others = [y for r, y in enumerate(ys) if r != me]
    if not others:
        return BlockPlan(rows=1, spacing_m=2.5, headland_m=world.spec.headland_m,
                         name=f"derived from world {world.spec.name!r}")
    left = sum(1 for y in others if y > ys[me]) >= len(others) / 2
    block = sorted((y for y in ys if (y >= ys[me]) == left or y == ys[me]), reverse=not left)
    if len(block) != len(ys):
        raise InvalidWorld("the derived plan needs the followed row at one edge of the block: write a plan "
                           "(--plan, docs/plan-format.md)")
    spacing = abs(block[-1] - block[0]) / (len(block) - 1)
    rounded = max(SPACING_ROUNDING_M, round(spacing / SPACING_ROUNDING_M) * SPACING_ROUNDING_M)
    return BlockPlan(rows=len(block), spacing_m=round(rounded, 1), headland_m=world.spec.headland_m,
                     block_side="left" if left else "right", first_face=WallSide.RIGHT,
                     name=f"derived from world {world.spec.name!r}")


def plan_faces(world: World, plan: BlockPlan, start: Pose2D) -> list[Face]:
    """The true face each of the plan's sides meets: the one nearest to where the plan puts it, 1 m along."""
    d = world.spec.follow.distance_m
    c, s = math.cos(start.yaw_rad), math.sin(start.yaw_rad)
    out = []
    for side in plan.sides(d):
        x, y = 1.0, side.face_y_m
        p = np.array([start.x_m + c * x - s * y, start.y_m + s * x + c * y])
        best = min(world.faces, key=lambda f: float(np.min(np.hypot(f.xy[:, 0] - p[0], f.xy[:, 1] - p[1]))))
        out.append(best)
    return out


def face_forward(face: Face, start: Pose2D, direction: int) -> bool:
    """True if a side driven ``direction`` (+1: along the start heading) goes from the face's first point on."""
    u = face.xy[-1] - face.xy[0]
    along = float(u[0] * math.cos(start.yaw_rad) + u[1] * math.sin(start.yaw_rad))
    return (along > 0) == (direction > 0)
