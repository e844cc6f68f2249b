"""A family of random vineyards for testing: :func:`draw_vineyard` draws a world spec from documented ranges.

Issue 14: a mission, a perception chain or a controller must hold on vineyards it has never seen, not only on the
built-in scenarios.  :class:`FamilyRanges` holds the ranges (the issue's values are the defaults) and
:func:`draw_vineyard` draws one valid :class:`~vinerow.sim.world.WorldSpec` from them with a numpy Generator (or
a seed).  ``vinerow sim --scenario random --seed N`` runs one (docs/world-format.md, "Random vineyards").

The block is drawn in its own frame (``u`` along the rows, ``v`` across, row 0 at ``v = 0``) and then rotated by
``heading_rad`` and moved to ``origin``:

* rows: ``rows`` of them; row ``r`` spans ``u`` from ``-a_r`` to ``length_m + b_r`` (``a_r, b_r`` uniform in
  ``[-stagger_m, stagger_m]``: staggered ends), sampled every ``sample_m``;
* spacing: ``v_{r+1}(u) - v_r(u) = spacing_m + e_r(u)`` with ``e_r`` linear along the block between two values
  drawn in ``[-irregularity_m, irregularity_m]`` (non-parallel rows; every local spacing within the irregularity
  of the nominal one);
* shape: every row follows the same lateral curve ``f(u) = a sin(k pi (u - u_0) / W)`` over the block's extent
  ``W`` (``k`` 1: a bend, 2 or 3: S-bends).  A *bent* block (``1 - curved_fraction`` of them) shifts the rows
  across the block (along v), so a row's lateral distance from its chord is at most ``|a|`` for ``k = 1`` and
  ``2 |a|`` otherwise: ``|a|`` is drawn so that it is within ``bend_m`` and the curvature ``|a| (k pi / W)^2``
  within ``1 / min_radius_m``.  A *curved* block offsets the rows along the curve's normal, and the curve's radius
  is ``min_radius_m`` to 3 times that plus the block's width, so every row's radius is at least ``min_radius_m``;
* gaps of missing vines: a count per row in ``gaps_per_row``, each ``gap_m`` long, at least ``gap_clear_m`` from
  the row ends and from each other (fewer if the row is too short for them);
* canopy: ``thickness_m`` and ``bottom_m`` ranges drawn inside their family ranges, ``porosity`` uniform;
* posts every ``post_spacing_m``, the headland ``headland_m``, and the world's own seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vinerow.errors import ConfigError
from vinerow.records import FloatArray
from vinerow.sim.world import CanopySpec, PostSpec, RowSpec, WorldSpec, validate_spec

Range = tuple[float, float]


@dataclass(frozen=True)
class FamilyRanges:
    """The ranges a random vineyard is drawn from (issue 14, "A world family for testing")."""

    rows: tuple[int, int] = (2, 6)  # number of rows (not in the issue: small enough for a quick block)
    spacing_m: Range = (1.8, 3.2)  # nominal row spacing
    irregularity_m: float = 0.3  # every local spacing within +-0.3 m of the nominal one
    length_m: Range = (10.0, 150.0)  # row length (including the stagger of the ends)
    stagger_m: float = 1.0  # each row end moves along the row by up to this (not in the issue: "staggered ends")
    bend_m: float = 0.5  # largest lateral distance of a row from its chord
    min_radius_m: float = 30.0  # smallest radius of curvature of a row
    curved_fraction: float = 0.5  # share of curved blocks (radius down to min_radius_m); the others are bent
    origin_m: float = 1000.0  # the block's first row starts within this of the world origin in x and y
    gaps_per_row: tuple[int, int] = (0, 2)  # number of gaps of missing vines per row (not in the issue)
    gap_m: Range = (0.5, 6.0)  # length of a gap
    gap_clear_m: float = 1.0  # a gap keeps this far from the row ends and from the next gap
    porosity: Range = (0.05, 0.35)
    thickness_m: Range = (0.15, 0.7)  # the canopy thickness range along a row is drawn inside this
    bottom_m: Range = (0.3, 0.8)  # the canopy bottom height range along a row is drawn inside this
    headland_m: Range = (3.0, 8.0)
    post_spacing_m: Range = (4.0, 8.0)
    sample_m: float = 0.5  # centreline points every this along the row

    def __post_init__(self) -> None:
        for name in ("spacing_m", "length_m", "gap_m", "porosity", "thickness_m", "bottom_m", "headland_m",
                     "post_spacing_m", "rows", "gaps_per_row"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
                raise ConfigError(f"FamilyRanges.{name} must be (min, max) with 0 <= min <= max, got {(lo, hi)!r}")
        for name in ("irregularity_m", "stagger_m", "bend_m", "origin_m", "gap_clear_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"FamilyRanges.{name} must be a number >= 0, got {value!r}")
        for name in ("min_radius_m", "sample_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"FamilyRanges.{name} must be positive, got {value!r}")
        if not 0.0 <= self.curved_fraction <= 1.0:
            raise ConfigError(f"FamilyRanges.curved_fraction must be in [0, 1], got {self.curved_fraction!r}")
        if self.rows[0] < 1 or any(isinstance(v, bool) or not isinstance(v, int) for v in self.rows):
            raise ConfigError(f"FamilyRanges.rows must be whole numbers >= 1, got {self.rows!r}")
        if self.spacing_m[0] - self.irregularity_m <= self.thickness_m[1]:
            raise ConfigError(f"FamilyRanges: the smallest spacing {self.spacing_m[0]:g} m minus the irregularity "
                              f"{self.irregularity_m:g} m must exceed the largest canopy thickness "
                              f"{self.thickness_m[1]:g} m (the canopies would overlap)")
        if self.length_m[1] - self.length_m[0] < 4 * self.stagger_m or self.length_m[0] < 1.0:
            raise ConfigError(f"FamilyRanges.length_m {self.length_m!r} must start at 1 m or more and be at least "
                              f"4 x stagger_m ({4 * self.stagger_m:g} m) wide: each end moves by up to the stagger")
        if self.bottom_m[1] >= CanopySpec().top_m[0]:
            raise ConfigError(f"FamilyRanges.bottom_m {self.bottom_m!r} must lie below the canopy top "
                              f"{CanopySpec().top_m!r}")
        if self.thickness_m[0] <= 0 or self.porosity[1] >= 1.0:
            raise ConfigError("FamilyRanges: thickness_m must be positive and porosity below 1")


@dataclass(frozen=True)
class DrawnVineyard:
    """A drawn world with the block-frame parameters it was drawn with (what the tests check it against)."""

    spec: WorldSpec
    heading_rad: float  # direction of the rows (+u) in the world frame
    origin: tuple[float, float]  # world position of the block frame's origin (row 0 at u = 0)
    spacing_m: float  # nominal spacing
    length_m: float  # nominal length (each row's own: its ends staggered by up to stagger_m)
    curved: bool  # a curved block (rows offset along the curve's normal) rather than a bent one
    bend_amplitude_m: float  # a of the lateral curve
    bend_waves: int  # k of the lateral curve
    ranges: FamilyRanges = field(default_factory=FamilyRanges)


def _uniform(rng: np.random.Generator, r: Range) -> float:
    return float(rng.uniform(r[0], r[1])) if r[1] > r[0] else float(r[0])


def _sub_range(rng: np.random.Generator, r: Range) -> Range:
    a, b = sorted((_uniform(rng, r), _uniform(rng, r)))
    return (a, b)


def _gaps(rng: np.random.Generator, length_m: float, ranges: FamilyRanges) -> tuple[tuple[float, float], ...]:
    """Gaps placed one after the other from the row start, each ``gap_clear_m`` clear of the last and the ends."""
    count = int(rng.integers(ranges.gaps_per_row[0], ranges.gaps_per_row[1] + 1))
    clear = ranges.gap_clear_m
    out: list[tuple[float, float]] = []
    start = clear
    for k in range(count):
        g = _uniform(rng, ranges.gap_m)
        room = length_m - clear - start - g - (count - k - 1) * (ranges.gap_m[0] + clear)
        if room < 0:
            break
        g0 = start + float(rng.uniform(0.0, room / max(1, count - k)))
        out.append((round(g0, 3), round(g0 + g, 3)))
        start = g0 + g + clear
    return tuple(out)


def _bend(rng: np.random.Generator, width_m: float, ranges: FamilyRanges) -> tuple[float, int]:
    """A bend's amplitude and number of half waves, within ``bend_m`` of the chord and ``min_radius_m``."""
    k = int(rng.integers(1, 4))
    limit = ranges.bend_m if k == 1 else ranges.bend_m / 2.0  # an S-bend's chord deviation is up to 2 |a|
    limit = min(limit, width_m ** 2 / ((k * math.pi) ** 2 * ranges.min_radius_m))
    return float(rng.uniform(-limit, limit)), k


def _curve(rng: np.random.Generator, width_m: float, block_m: float, ranges: FamilyRanges) -> tuple[float, int]:
    """A curve's amplitude and half waves: the base curve's radius ``min_radius_m + block_m`` to 3 times that.

    The rows are offset along the base curve's normal by up to ``block_m`` on either side of its bends, so each
    row's radius stays at or above ``min_radius_m``.
    """
    k = int(rng.integers(1, 4))
    radius = float(rng.uniform(ranges.min_radius_m, 3.0 * ranges.min_radius_m)) + block_m
    amp = width_m ** 2 / ((k * math.pi) ** 2 * radius)
    return amp * float(rng.choice([-1.0, 1.0])), k


def _row_xy(u: FloatArray, w: FloatArray, shape: tuple[float, int, float], offset: FloatArray,
            curved: bool) -> FloatArray:
    """Block-frame points of one row: the lateral curve ``a sin(k pi w)`` (``shape = (a, k, W)``) and the row's
    offset across the block (along v for a bent block, along the curve's normal for a curved one)."""
    amp, waves, width = shape
    phase = waves * math.pi * w
    v = amp * np.sin(phase)
    if not curved:
        return np.column_stack([u, v + offset])
    slope = amp * waves * math.pi / width * np.cos(phase)
    norm = np.sqrt(1.0 + slope * slope)
    return np.column_stack([u - offset * slope / norm, v + offset / norm])


def draw_block(rng: np.random.Generator | int, ranges: FamilyRanges = FamilyRanges()) -> DrawnVineyard:
    """One random vineyard and the parameters it was drawn with (see the module docstring)."""
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng([_seed(rng), 14])
    n_rows = int(gen.integers(ranges.rows[0], ranges.rows[1] + 1))
    spacing = _uniform(gen, ranges.spacing_m)
    s = ranges.stagger_m
    length = _uniform(gen, (ranges.length_m[0] + 2 * s, ranges.length_m[1] - 2 * s))
    heading = float(gen.uniform(-math.pi, math.pi))
    origin = (float(gen.uniform(-ranges.origin_m, ranges.origin_m)),
              float(gen.uniform(-ranges.origin_m, ranges.origin_m)))
    u_lo, u_hi = -s, length + s
    width = u_hi - u_lo
    curved = bool(gen.uniform() < ranges.curved_fraction)
    block = (n_rows - 1) * (spacing + ranges.irregularity_m)
    amp, waves = _curve(gen, width, block, ranges) if curved else _bend(gen, width, ranges)
    irr = gen.uniform(-ranges.irregularity_m, ranges.irregularity_m, size=(max(0, n_rows - 1), 2))
    c, sn = math.cos(heading), math.sin(heading)
    rows = []
    for r in range(n_rows):
        a0, a1 = gen.uniform(-s, s, size=2)
        u = _samples(float(-a0), float(length + a1), ranges.sample_m)
        w = (u - u_lo) / width
        offset = r * spacing + np.sum(irr[:r, 0]) * (1.0 - w) + np.sum(irr[:r, 1]) * w
        bxy = _row_xy(u, w, (amp, waves, width), offset, curved)
        xy = _cut(np.column_stack([origin[0] + c * bxy[:, 0] - sn * bxy[:, 1],
                                   origin[1] + sn * bxy[:, 0] + c * bxy[:, 1]]), ranges.length_m[1])
        row_len = float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))
        rows.append(RowSpec(f"row{r}", tuple((float(x), float(y)) for x, y in xy), _gaps(gen, row_len, ranges)))
    spec = WorldSpec(
        seed=int(gen.integers(0, 2**31 - 1)),
        rows=tuple(rows),
        canopy=CanopySpec(thickness_m=_sub_range(gen, ranges.thickness_m), bottom_m=_sub_range(gen, ranges.bottom_m),
                          porosity=_uniform(gen, ranges.porosity)),
        posts=PostSpec(spacing_m=_uniform(gen, ranges.post_spacing_m)),
        headland_m=_uniform(gen, ranges.headland_m),
        name="random",
    )
    validate_spec(spec)
    return DrawnVineyard(spec, heading, origin, spacing, length, curved, amp, waves, ranges)


def _seed(seed: object) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"draw_vineyard: the seed must be an integer >= 0 or a numpy Generator, got {seed!r}")
    return int(seed)


def _cut(xy: FloatArray, max_length_m: float) -> FloatArray:
    """The polyline up to ``max_length_m`` of arc length (the lateral curve makes it a little longer than its span)."""
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    if s[-1] <= max_length_m:
        return xy
    keep = s < max_length_m
    end = [np.interp(max_length_m, s, xy[:, 0]), np.interp(max_length_m, s, xy[:, 1])]
    return np.vstack([xy[keep], end])


def _samples(u0: float, u1: float, step_m: float) -> FloatArray:
    n = max(2, math.ceil((u1 - u0) / step_m) + 1)
    return np.linspace(u0, u1, n)


def draw_vineyard(rng: np.random.Generator | int, ranges: FamilyRanges = FamilyRanges()) -> WorldSpec:
    """A random, valid world spec drawn from ``ranges``; the same seed (or Generator state) gives the same world.

    >>> from vinerow.sim.world import World
    >>> world = World.from_spec(draw_vineyard(7))  # doctest: +SKIP
    """
    return draw_block(rng, ranges).spec
