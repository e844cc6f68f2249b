"""A block plan a user writes: how many rows, how far apart, which way the block goes, how to visit it.

Not in the thesis.  The plan is all the mission knows about a block before it
drives (docs/plan-format.md): no map of the faces.  Its frame is the
*plan frame*: the robot's start pose, x forward along the first row side, y to
the robot's left (metres).  The robot starts at the entry of the first side,
pointing along it, at the set distance from its face.

From the plan, :meth:`BlockPlan.sides` gives the nominal row sides in visiting
order: which row, which face (``"left"``: the face on the plan frame's +y
side of the row, ``"right"``: on its -y side), the driving direction along
plan x (+1 forwards, -1 back), and where the face nominally is (its y).  The
mission learns the real lines while it drives (``control.rows``); the plan's
numbers only say where to look.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from vinerow.checks import check_choice, check_in_range, check_integer, check_positive
from vinerow.errors import ConfigError
from vinerow.records import WallSide

PLAN_FORMAT = "vinerow-plan"
TURN_ORDERS = ("alleys",)
SIDES = ("left", "right")
MAX_PLAN_ROWS = 1000  # as the world file's MAX_ROWS


@dataclass(frozen=True)
class PlannedSide:
    """One row side as the plan expects it (plan frame)."""

    index: int
    row: int
    face: str  # "left": the row's +y face in the plan frame, "right": its -y face
    direction: int  # +1: driven along plan +x, -1: along -x
    face_y_m: float  # nominal y of the face

    @property
    def name(self) -> str:
        return f"row{self.row}.{self.face}"


@dataclass(frozen=True)
class BlockPlan:
    """What a user knows about a block (plan frame: the start pose, x along the first side, y left).

    ``row_end_points``, if given, are per row the two ends of its trellis line
    ``((x0, y0), (x1, y1))`` in the plan frame (a field map, a GNSS survey),
    known to ``end_uncertainty_m``; ``row_length_m`` an approximate length
    known to ``row_length_uncertainty_m``.  Both are priors of the row end only.
    """

    rows: int
    spacing_m: float  # nominal distance between neighbouring rows' trellis lines
    headland_m: float  # open ground available beyond the row ends for the turns
    block_side: str = "left"  # where the other rows lie, seen from the start pose
    first_face: str = WallSide.RIGHT  # on which side of the robot the first face is (the camera's side)
    turn_order: str = "alleys"  # every face, alley by alley (docs/plan-format.md)
    canopy_width_m: float = 0.45  # approximate canopy wall thickness (the default block's 0.3-0.6 m)
    spacing_tolerance_m: float = 0.4  # a face seen this far from where the plan puts it is still the one sought
    row_length_m: float | None = None
    row_length_uncertainty_m: float = 1.0
    row_end_points: tuple[tuple[tuple[float, float], tuple[float, float]], ...] | None = None
    end_uncertainty_m: float = 0.5
    max_sides: int | None = None  # visit only the first this many sides of the order (a part of the block)
    name: str = ""

    def __post_init__(self) -> None:
        check_integer(self.rows, "plan.rows", minimum=1, maximum=MAX_PLAN_ROWS)
        check_positive(self.spacing_m, "plan.spacing_m")
        check_positive(self.headland_m, "plan.headland_m")
        check_choice(self.block_side, "plan.block_side", SIDES)
        check_choice(self.first_face, "plan.first_face", SIDES)
        check_choice(self.turn_order, "plan.turn_order", TURN_ORDERS)
        check_positive(self.canopy_width_m, "plan.canopy_width_m")
        if self.canopy_width_m >= self.spacing_m:
            raise ConfigError(f"plan.canopy_width_m ({self.canopy_width_m:g}) must be less than plan.spacing_m "
                              f"({self.spacing_m:g}): there must be an alley between the rows")
        check_in_range(self.spacing_tolerance_m, "plan.spacing_tolerance_m", 0.0, 0.5 * self.spacing_m,
                       low_open=True)
        if self.row_length_m is not None:
            check_positive(self.row_length_m, "plan.row_length_m")
        check_positive(self.row_length_uncertainty_m, "plan.row_length_uncertainty_m", allow_zero=True)
        check_positive(self.end_uncertainty_m, "plan.end_uncertainty_m", allow_zero=True)
        if self.max_sides is not None:
            check_integer(self.max_sides, "plan.max_sides", minimum=1, maximum=2 * self.rows)
        if not isinstance(self.name, str):
            raise ConfigError(f"plan.name must be text, got {self.name!r}")
        ends = self.row_end_points
        if ends is not None:
            if not isinstance(ends, tuple) or len(ends) != self.rows:
                raise ConfigError(f"plan.row_end_points must give both ends of each of the {self.rows} rows")
            for i, pair in enumerate(ends):
                _check_end_pair(pair, f"plan.row_end_points[{i}]")

    # --- the sides in visiting order ------------------------------------------------------------

    def sides(self, distance_m: float) -> tuple[PlannedSide, ...]:
        """The nominal row sides in visiting order for a robot ``distance_m`` from the face it follows.

        ``turn_order="alleys"``: the start row's first face, then, alley by
        alley, the two faces of each alley (each driven back the way the last
        one came), and, when the block lies on the far side of the start row
        from the camera, the start row's other (outer) face last, reached
        through the far headland.  Every face of the block, ``2 * rows`` sides
        (the first ``max_sides`` of them, if set).
        """
        check_positive(distance_m, "distance_m")
        # canonical frame: the camera looks right (mirror y for a left camera)
        m = 1.0 if self.first_face == WallSide.RIGHT else -1.0
        block_left = (self.block_side == "left") == (m > 0)
        half = 0.5 * self.canopy_width_m
        sigma = 1.0 if block_left else -1.0
        centre = [-(distance_m + half) + sigma * r * self.spacing_m for r in range(self.rows)]
        order: list[tuple[int, str, int]] = []  # (row, canonical face, direction)
        if block_left:
            order.append((0, "left", 1))
            for r in range(1, self.rows):
                order += [(r, "right", -1), (r, "left", 1)]
            order.append((0, "right", -1))
        else:
            for r in range(self.rows):
                order += [(r, "left", 1), (r, "right", -1)]
        out = []
        if self.max_sides is not None:
            order = order[:self.max_sides]
        for i, (r, face, direction) in enumerate(order):
            y = centre[r] + (half if face == "left" else -half)
            name = face if m > 0 else ("right" if face == "left" else "left")
            out.append(PlannedSide(i, r, name, direction, m * y))
        return tuple(out)

    # --- dict form (the plan file) --------------------------------------------------------------

    @classmethod
    def from_dict(cls, data: Any) -> BlockPlan:
        """A plan from a JSON / YAML object (docs/plan-format.md); ConfigError naming the field if it is wrong."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"a plan must be an object (mapping) of fields, got {type(data).__name__}")
        known = {"format", "version", *_FIELDS}
        unknown = sorted(str(k) for k in data if k not in known)
        if unknown:
            raise ConfigError(f"plan: unknown field {unknown[0]!r} (docs/plan-format.md lists the fields)")
        if "format" in data and data["format"] != PLAN_FORMAT:
            raise ConfigError(f"plan.format must be {PLAN_FORMAT!r}, got {data['format']!r}")
        if "version" not in data:
            raise ConfigError("plan.version is required (the integer 1)")
        version = data["version"]
        if isinstance(version, bool) or version != 1 or not isinstance(version, int):
            raise ConfigError(f"plan.version must be the integer 1, got {version!r}")
        for name in ("rows", "spacing_m", "headland_m"):
            if name not in data:
                raise ConfigError(f"plan.{name} is required")
        kwargs: dict[str, Any] = {}
        for name in _FIELDS:
            if name not in data:
                continue
            value = data[name]
            if name == "row_end_points":
                value = None if value is None else _end_points(value)
            elif name in _NUMBERS and value is not None:
                value = _number(value, f"plan.{name}")
            kwargs[name] = value
        return cls(**kwargs)

    def to_dict(self) -> dict[str, Any]:
        """The plan as :meth:`from_dict` reads it (lists for tuples)."""
        out: dict[str, Any] = {"format": PLAN_FORMAT, "version": 1}
        for name in _FIELDS:
            value = getattr(self, name)
            if name == "row_end_points" and value is not None:
                value = [[list(a), list(b)] for a, b in value]
            out[name] = value
        return out


_FIELDS = ("name", "rows", "spacing_m", "headland_m", "block_side", "first_face", "turn_order", "canopy_width_m",
           "spacing_tolerance_m", "row_length_m", "row_length_uncertainty_m", "row_end_points", "end_uncertainty_m",
           "max_sides")
_NUMBERS = {"spacing_m", "headland_m", "canopy_width_m", "spacing_tolerance_m", "row_length_m",
            "row_length_uncertainty_m", "end_uncertainty_m"}


def _number(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{name} must be a number, got {value!r}")
    return float(value)


def _point(value: Any, name: str) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ConfigError(f"{name} must be a point [x, y], got {value!r}")
    x, y = (_number(v, name) for v in value)
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    return x, y


def _end_points(value: Any) -> tuple[tuple[tuple[float, float], tuple[float, float]], ...]:
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"plan.row_end_points must be a list of [[x0, y0], [x1, y1]] per row, got {value!r}")
    out = []
    for i, pair in enumerate(value):
        where = f"plan.row_end_points[{i}]"
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            raise ConfigError(f"{where} must be the row's two ends [[x0, y0], [x1, y1]], got {pair!r}")
        out.append((_point(pair[0], f"{where}[0]"), _point(pair[1], f"{where}[1]")))
    return tuple(out)


def _check_end_pair(pair: Any, where: str) -> None:
    if not isinstance(pair, tuple) or len(pair) != 2:
        raise ConfigError(f"{where} must be the row's two ends ((x0, y0), (x1, y1))")
    a, b = (_point(p, f"{where}[{k}]") for k, p in enumerate(pair))
    if math.hypot(b[0] - a[0], b[1] - a[1]) < 1.0:
        raise ConfigError(f"{where}: the row's ends must be at least 1 m apart")
