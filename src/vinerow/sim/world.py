"""The simulated vineyard block: rows, canopy walls, posts, trunks, ground, headlands and soil regions.

A world is described by a :class:`WorldSpec` (what a user writes as JSON, see
``docs/world-format.md``) and built into a :class:`World`: per row a
centreline resampled every ``station_m`` metres, the two canopy faces as
polylines in the world frame (x, y; z up; the ground is ``z = 0``), the canopy
bottom and top heights at each station, gap flags, posts and vine trunks.
Everything random (canopy thickness and height along the row, leaf texture,
holes) comes from ``numpy.random.default_rng`` seeded with the world's seed,
so the same file gives the same world.

Face names: walking along a row's centreline from its first to its last
point, the ``left`` face is on the left (``+normal``) and the ``right`` face
on the right.  A right-looking camera follows the ``left`` face driving
forwards along the row (start to end) and the ``right`` face driving
backwards (end to start).
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vinerow.checks import check_finite, check_positive
from vinerow.errors import InvalidWorld
from vinerow.files import read_regular_file
from vinerow.records import FloatArray, Pose2D
from vinerow.sim.faults import MAX_FAULTS, FaultSpec, fault_from_dict, fault_to_dict

FORMAT_NAME = "vinerow-world"
FORMAT_VERSION = 1
FACE_SIDES = ("left", "right")
# "firm" is rigid ground (no sinkage, no slip model); every other soil name must be in
# vinerow.terramechanics.soils (e.g. "dry sand", "sandy loam", "lean clay").
FIRM = "firm"


# --- specification (what a JSON world file holds) ----------------------------------------------


@dataclass(frozen=True)
class CanopySpec:
    """Canopy wall dimensions: each value is drawn smoothly along the row between (min, max)."""

    thickness_m: tuple[float, float] = (0.3, 0.6)  # issue 3: random thickness about 0.3 to 0.6 m
    bottom_m: tuple[float, float] = (0.45, 0.6)  # height of the lowest leaves (trunk zone below)
    top_m: tuple[float, float] = (1.7, 2.0)  # height of the canopy top
    correlation_m: float = 4.0  # shortest wavelength of the smooth thickness/height variation
    porosity: float = 0.08  # fraction of the face where the view goes into or through the canopy
    relief_m: float = 0.015  # standard deviation of the leaf surface about the face (m)
    station_m: float = 0.1  # resampling step of the faces along the row


@dataclass(frozen=True)
class PostSpec:
    """Trellis posts on the row centreline and vine trunks between them."""

    spacing_m: float = 5.0  # posts every 5 m (issue 3)
    radius_m: float = 0.04
    height_m: float = 2.1
    vine_spacing_m: float = 1.0  # trunks every metre; 0 for none
    trunk_radius_m: float = 0.03
    end_posts: bool = True  # posts at both row ends (False: only the inner ones, at multiples of spacing_m)


@dataclass(frozen=True)
class SoilRegion:
    """A polygon (world x, y in metres) of a named soil; later regions win over earlier ones."""

    soil: str
    polygon: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class RowSpec:
    """One vine row: a centreline polyline and the gaps (missing vines) as arc-length intervals."""

    name: str
    centerline: tuple[tuple[float, float], ...]
    gaps: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class FollowSpec:
    """Which canopy face the robot follows, at which distance of base_link from the face."""

    row: int = 0
    face: str = "left"
    distance_m: float = 0.6  # B.4 d_des


@dataclass(frozen=True)
class WorldSpec:
    seed: int
    rows: tuple[RowSpec, ...]
    canopy: CanopySpec = field(default_factory=CanopySpec)
    posts: PostSpec = field(default_factory=PostSpec)
    soil: str = "firm"
    soil_regions: tuple[SoilRegion, ...] = ()
    headland_m: float = 6.0
    follow: FollowSpec = field(default_factory=FollowSpec)
    name: str = "world"
    faults: tuple[FaultSpec, ...] = ()  # injected into a run (vinerow.sim.faults; docs/world-format.md, "faults")


# --- geometry helpers ---------------------------------------------------------------------------


def _seg_intersect(p1: FloatArray, p2: FloatArray, q1: FloatArray, q2: FloatArray) -> bool:
    """Proper or touching intersection of segments p1p2 and q1q2."""

    def orient(a: FloatArray, b: FloatArray, c: FloatArray) -> float:
        return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    return (d1 * d2 <= 0.0) and (d3 * d4 <= 0.0) and not (d1 == d2 == 0.0)


def polyline_self_crosses(points: FloatArray) -> bool:
    """True if two non-adjacent segments of the polyline intersect (sweep-ordered: near-linear for a row)."""
    from vinerow.sim._world_checks import self_crosses

    return len(points) > 3 and self_crosses(points)


def polylines_cross(a: FloatArray, b: FloatArray) -> bool:
    from vinerow.sim._world_checks import cross

    return cross(a, b)


def _point_polyline_distance(p: FloatArray, line: FloatArray) -> FloatArray:
    """Distance of each point (N, 2) to a polyline (M, 2)."""
    a, b = line[:-1], line[1:]
    ab = b - a
    len2 = np.maximum(np.sum(ab * ab, axis=1), 1e-18)
    u = np.clip(((p[:, None, 0] - a[:, 0]) * ab[:, 0] + (p[:, None, 1] - a[:, 1]) * ab[:, 1]) / len2, 0.0, 1.0)
    dx = p[:, None, 0] - (a[:, 0] + u * ab[:, 0])
    dy = p[:, None, 1] - (a[:, 1] + u * ab[:, 1])
    return np.asarray(np.sqrt(dx * dx + dy * dy).min(axis=1))


def _min_distance(a: FloatArray, b: FloatArray, step_m: float = 0.25) -> float:
    """Smallest distance between two polylines (sampled every ``step_m``; exact at their vertices)."""
    pa, _ = resample(a, step_m)
    pb, _ = resample(b, step_m)
    return float(min(_point_polyline_distance(np.vstack([pa, a]), b).min(),
                     _point_polyline_distance(np.vstack([pb, b]), a).min()))


def arc_length(points: FloatArray) -> FloatArray:
    seg = np.hypot(*np.diff(points, axis=0).T)
    return np.concatenate([[0.0], np.cumsum(seg)])


def resample(points: FloatArray, step_m: float) -> tuple[FloatArray, FloatArray]:
    """Points every ``step_m`` along a polyline (last point included) and their arc lengths."""
    s = arc_length(points)
    n = max(2, math.ceil(s[-1] / step_m) + 1)
    s_new = np.linspace(0.0, s[-1], n)
    x = np.interp(s_new, s, points[:, 0])
    y = np.interp(s_new, s, points[:, 1])
    return np.column_stack([x, y]), s_new


def _smooth_profile(rng: np.random.Generator, s: FloatArray, lo: float, hi: float, wavelength_m: float) -> FloatArray:
    """A smooth random profile along ``s`` spanning about [lo, hi]: a few sinusoids of wavelength >= wavelength_m."""
    if hi <= lo:
        return np.full_like(s, lo)
    acc = np.zeros_like(s)
    for k in range(4):
        lam = wavelength_m * (1.0 + 1.7 * k + rng.uniform(0.0, 1.0))
        acc += rng.uniform(0.5, 1.0) * np.sin(2.0 * math.pi * s / lam + rng.uniform(0.0, 2.0 * math.pi))
    amp = float(np.max(np.abs(acc))) or 1.0
    return lo + (hi - lo) * 0.5 * (1.0 + acc / amp)


def point_in_polygon(x: float, y: float, poly: FloatArray) -> bool:
    inside = False
    n = len(poly)
    j = n - 1
    for i in range(n):
        xi, yi = poly[i]
        xj, yj = poly[j]
        if (yi > y) != (yj > y) and x < (xj - xi) * (y - yi) / (yj - yi) + xi:
            inside = not inside
        j = i
    return inside


# --- the built world ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Face:
    """One canopy face of one row: a polyline in the world frame with the canopy's extent at each station.

    ``outward`` is the unit normal pointing out of the canopy at each station;
    ``present[i]`` says whether the segment between station i and i+1 has vines
    (False in gaps).
    """

    row: int
    side: str
    xy: FloatArray  # (N, 2) face polyline, world frame
    s_m: FloatArray  # (N,) arc length along the row centreline at each station
    outward: FloatArray  # (N, 2)
    thickness_m: FloatArray  # (N,) canopy thickness (distance to the opposite face)
    bottom_m: FloatArray  # (N,)
    top_m: FloatArray  # (N,)
    present: NDArray[np.bool_]  # (N-1,)

    @property
    def name(self) -> str:
        return f"row{self.row}.{self.side}"


@dataclass
class World:
    """A built vineyard: faces, posts, trunks and the texture the camera sees; build with :meth:`from_spec`."""

    spec: WorldSpec
    faces: list[Face]
    posts: FloatArray  # (P, 4): x, y, radius, height
    centerlines: list[FloatArray]  # per row (N, 2) resampled centreline
    row_s: list[FloatArray]  # per row (N,) arc length
    texture: NDArray[np.float32]  # (F, TH, TW) depth offset into the canopy (m) per face, tiled
    texture_cell_m: float
    bounds: tuple[float, float, float, float]  # x_min, x_max, y_min, y_max incl. headlands

    @classmethod
    def from_spec(cls, spec: WorldSpec) -> World:
        validate_spec(spec)
        c = spec.canopy
        faces: list[Face] = []
        centerlines: list[FloatArray] = []
        row_s: list[FloatArray] = []
        posts: list[tuple[float, float, float, float]] = []
        for r, row in enumerate(spec.rows):
            pts = np.asarray(row.centerline, dtype=np.float64)
            cl, s = resample(pts, c.station_m)
            centerlines.append(cl)
            row_s.append(s)
            tangent = np.gradient(cl, axis=0)
            tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
            normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
            rng = np.random.default_rng([spec.seed, r])
            # each face's offset from the centreline varies on its own within half the thickness range
            half_lo, half_hi = 0.5 * c.thickness_m[0], 0.5 * c.thickness_m[1]
            off_left = _smooth_profile(rng, s, half_lo, half_hi, c.correlation_m)
            off_right = _smooth_profile(rng, s, half_lo, half_hi, c.correlation_m)
            thick = off_left + off_right
            bottom = _smooth_profile(rng, s, c.bottom_m[0], c.bottom_m[1], c.correlation_m)
            top = _smooth_profile(rng, s, c.top_m[0], c.top_m[1], c.correlation_m)
            mid = 0.5 * (s[1:] + s[:-1])
            present = np.ones(len(s) - 1, dtype=bool)
            for g0, g1 in row.gaps:
                present &= ~((mid >= g0) & (mid <= g1))
            left = cl + normal * off_left[:, None]
            right = cl - normal * off_right[:, None]
            faces.append(Face(r, "left", left, s, normal.copy(), thick, bottom, top, present))
            faces.append(Face(r, "right", right, s, -normal, thick, bottom, top, present.copy()))
            p = spec.posts
            for sp in np.arange(0.0, s[-1] + 1e-9, p.spacing_m):
                if not p.end_posts and (sp < 1e-9 or sp > s[-1] - 1e-9):
                    continue
                x, y = np.interp(sp, s, cl[:, 0]), np.interp(sp, s, cl[:, 1])
                posts.append((float(x), float(y), p.radius_m, p.height_m))
            if p.vine_spacing_m > 0:
                for sv in np.arange(p.vine_spacing_m * 0.5, s[-1], p.vine_spacing_m):
                    if any(g0 <= sv <= g1 for g0, g1 in row.gaps):
                        continue
                    if np.min(np.abs(sv - np.arange(0.0, s[-1] + 1e-9, p.spacing_m))) < 2 * p.radius_m:
                        continue
                    x, y = np.interp(sv, s, cl[:, 0]), np.interp(sv, s, cl[:, 1])
                    b = float(np.interp(sv, s, bottom))
                    posts.append((float(x), float(y), p.trunk_radius_m, b + 0.05))
        texture, cell = _make_texture(spec, len(faces))
        allpts = np.concatenate(centerlines)
        h = spec.headland_m
        bounds = (
            float(allpts[:, 0].min() - h),
            float(allpts[:, 0].max() + h),
            float(allpts[:, 1].min() - h),
            float(allpts[:, 1].max() + h),
        )
        return cls(spec, faces, np.asarray(posts, dtype=np.float64).reshape(-1, 4), centerlines, row_s,
                   texture, cell, bounds)

    # --- queries -------------------------------------------------------------------------------

    def face(self, row: int, side: str) -> Face:
        for f in self.faces:
            if f.row == row and f.side == side:
                return f
        raise InvalidWorld(f"follow: no face {side!r} on row {row}")

    @property
    def followed_face(self) -> Face:
        return self.face(self.spec.follow.row, self.spec.follow.face)

    @functools.cached_property
    def canopy_quads(self) -> tuple[FloatArray, NDArray[np.int64]]:
        """The canopy between each row's two faces for the collision check, computed once.

        One convex quad per present segment, ``(Q, 12)``: the corners (left i, left i+1, right i+1,
        right i; x, y each) then the bounding box (x min, x max, y min, y max); and the row of each quad.
        """
        quads = []
        rows = []
        for r in range(len(self.spec.rows)):
            left, right = self.face(r, "left"), self.face(r, "right")
            i = np.nonzero(left.present)[0]
            q = np.column_stack([left.xy[i], left.xy[i + 1], right.xy[i + 1], right.xy[i]])
            xs, ys = q[:, 0::2], q[:, 1::2]
            quads.append(np.column_stack([q, xs.min(axis=1), xs.max(axis=1), ys.min(axis=1), ys.max(axis=1)]))
            rows.append(np.full(len(i), r))
        return np.ascontiguousarray(np.concatenate(quads)), np.concatenate(rows)

    def soil_at(self, x_m: float, y_m: float) -> str:
        """Name of the soil under a world point (the last soil region containing it, else the default)."""
        name = self.spec.soil
        for region in self.spec.soil_regions:
            if point_in_polygon(x_m, y_m, np.asarray(region.polygon, dtype=np.float64)):
                name = region.soil
        return name

    def start_pose(self, follow: FollowSpec | None = None, along_m: float = 0.5) -> Pose2D:
        """A pose at the followed distance from the face, ``along_m`` into the row, facing along it."""
        f = follow or self.spec.follow
        face = self.face(f.row, f.face)
        forward = f.face == "left"
        s = face.s_m
        s_target = along_m if forward else s[-1] - along_m
        x, y = np.interp(s_target, s, face.xy[:, 0]), np.interp(s_target, s, face.xy[:, 1])
        nx, ny = np.interp(s_target, s, face.outward[:, 0]), np.interp(s_target, s, face.outward[:, 1])
        norm = math.hypot(nx, ny)
        nx, ny = nx / norm, ny / norm
        # robot on the outward side; camera (right side) facing the face
        px, py = x + nx * f.distance_m, y + ny * f.distance_m
        yaw = math.atan2(-nx, ny)  # the robot's right, (sin yaw, -cos yaw), points at the face (-outward)
        return Pose2D(float(px), float(py), yaw)


def _make_texture(spec: WorldSpec, n_faces: int) -> tuple[NDArray[np.float32], float]:
    """Leaf surface relief and holes: depth offset (m) behind the face, per face, tiled 10.24 m x 2.56 m."""
    cell = 0.02
    th, tw = 128, 512
    rng = np.random.default_rng([spec.seed, 1_000_003])
    c = spec.canopy
    tex = np.empty((n_faces, th, tw), dtype=np.float32)
    for f in range(n_faces):
        relief = rng.normal(0.0, c.relief_m, size=(th // 2, tw // 2))
        relief = np.repeat(np.repeat(relief, 2, axis=0), 2, axis=1)
        # holes come in leaf-sized blobs (about 8 cm)
        hole = rng.uniform(size=(th // 4, tw // 4)) < c.porosity
        hole = np.repeat(np.repeat(hole, 4, axis=0), 4, axis=1)
        depth = rng.uniform(0.05, 1.0, size=(th // 4, tw // 4))
        depth = np.repeat(np.repeat(depth, 4, axis=0), 4, axis=1)
        tex[f] = np.where(hole, depth, relief).astype(np.float32)
    return tex, cell


# --- validation ---------------------------------------------------------------------------------

# Limits where the work multiplies (docs/world-format.md, docs/reliability.md); each is checked before anything
# is built and refused in one line naming it.  A vineyard block is some 10 to 100 rows of 50 to 300 m.
MAX_WORLD_FILE_BYTES = 64 << 20
MAX_ROWS = 1000
MAX_VERTICES = 100_000  # per centreline, and per soil polygon
MAX_SOIL_REGIONS = 1000
MAX_COORD_M = 1e5  # |x|, |y| of every point: 100 km from the origin
MAX_ROW_LENGTH_M = 10_000.0
MAX_LENGTH_M = 10_000.0  # every other length (thickness, heights, radii, spacings, headland, distances)
MIN_STATION_M = 0.005
MAX_STATIONS = 2_000_000  # stations of all rows (each is a point on two faces)
MAX_POSTS = 1_000_000  # posts and vine trunks of all rows
MAX_TURN_DEG = 90.0  # a row turns at most this much at a vertex: more is a centreline folding back on itself


def _check_limit(value: float, limit: float, what: str) -> None:
    if value > limit:
        raise InvalidWorld(f"{what} {value:g} is over the limit of {limit:g} (docs/world-format.md)")


def _check_points(pts: FloatArray, where: str) -> None:
    if not np.all(np.isfinite(pts)):
        raise InvalidWorld(f"{where} must hold finite numbers")
    _check_limit(float(np.max(np.abs(pts))), MAX_COORD_M, f"{where}: a coordinate of")


def _check_folds(pts: FloatArray, where: str) -> None:
    """Refuse a vertex where the centreline turns by more than MAX_TURN_DEG (it folds back on itself)."""
    d = np.diff(pts, axis=0)
    if len(d) < 2:
        return
    dot = np.sum(d[1:] * d[:-1], axis=1)
    norm = np.hypot(d[1:, 0], d[1:, 1]) * np.hypot(d[:-1, 0], d[:-1, 1])
    bad = np.flatnonzero(dot < norm * math.cos(math.radians(MAX_TURN_DEG)) - 1e-12 * norm)
    if bad.size:
        i = int(bad[0]) + 1
        raise InvalidWorld(f"{where} turns back at point {i} {pts[i].tolist()} (a turn of "
                           f"more than {MAX_TURN_DEG:g} deg at one vertex: the row would fold onto itself)")


def _check_work(spec: WorldSpec, lengths: list[float]) -> None:
    """Refuse a world whose stations or posts would exceed the limits (before anything is allocated)."""
    c, p = spec.canopy, spec.posts
    stations = sum(length / c.station_m + 1 for length in lengths)
    _check_limit(stations, MAX_STATIONS, f"stations (row length / canopy.station_m {c.station_m:g} m), in all, of")
    posts = sum(length / p.spacing_m + 1 + (length / p.vine_spacing_m if p.vine_spacing_m > 0 else 0)
                for length in lengths)
    _check_limit(posts, MAX_POSTS, "posts and trunks (row length / posts.spacing_m and posts.vine_spacing_m), "
                 "in all, of")


def _close_row_pairs(lines: list[FloatArray], margin_m: float) -> list[tuple[int, int]]:
    """Pairs of rows whose bounding boxes, grown by ``margin_m``, overlap.

    A sweep along the axis on which the boxes overlap least (across the rows of a block), so a block of
    parallel rows costs O(R log R), not an all-pairs loop.
    """
    boxes = np.array([[ln[:, 0].min(), ln[:, 0].max(), ln[:, 1].min(), ln[:, 1].max()] for ln in lines]) + np.array(
        [-margin_m, margin_m, -margin_m, margin_m])
    spans = [float(np.sum(boxes[:, 2 * k + 1] - boxes[:, 2 * k]) / max(np.ptp(boxes[:, 2 * k:2 * k + 2]), 1e-9))
             for k in (0, 1)]
    lo, hi = (0, 1) if spans[0] <= spans[1] else (2, 3)
    olo, ohi = (2, 3) if lo == 0 else (0, 1)
    order = np.argsort(boxes[:, lo], kind="stable").tolist()
    pairs = []
    for k, a in enumerate(order):
        for b in order[k + 1:]:
            if boxes[b, lo] > boxes[a, hi]:
                break
            if boxes[b, olo] <= boxes[a, ohi] and boxes[a, olo] <= boxes[b, ohi]:
                pairs.append((min(a, b), max(a, b)))
    return sorted(pairs)


def _known_soil(name: str) -> bool:
    if name == FIRM:
        return True
    from vinerow.errors import SoilError
    from vinerow.terramechanics.soils import get_soil

    try:
        get_soil(name)
    except SoilError:
        return False
    return True


def _check_range(value: tuple[float, float], name: str, positive: bool = True) -> None:
    """A ``(min, max)`` interval of lengths within the world's length limit."""
    lo, hi = (check_finite(v, name, InvalidWorld) for v in value)
    _check_limit(max(abs(lo), abs(hi)), MAX_LENGTH_M, f"{name}: a length of")
    if positive and lo < 0:
        raise InvalidWorld(f"{name} must not be negative, got {value!r}")
    if lo > hi:
        raise InvalidWorld(f"{name} must be (min, max) with min <= max, got {value!r}")


def _check_pos(value: float, name: str, allow_zero: bool = False) -> None:
    """A length > 0 (``>= 0`` with ``allow_zero``) within the world's length limit."""
    _check_limit(check_positive(value, name, InvalidWorld, allow_zero=allow_zero), MAX_LENGTH_M,
                 f"{name}: a length of")


def validate_spec(spec: WorldSpec) -> None:
    """Raise :class:`InvalidWorld` naming the field if the world is impossible."""
    if not spec.rows:
        raise InvalidWorld("rows: a world needs at least one row")
    _check_limit(len(spec.rows), MAX_ROWS, "rows: the number of rows")
    _check_limit(len(spec.soil_regions), MAX_SOIL_REGIONS, "soil_regions: the number of regions")
    c = spec.canopy
    _check_range(c.thickness_m, "canopy.thickness_m")
    if c.thickness_m[0] <= 0:
        raise InvalidWorld(f"canopy.thickness_m must be positive, got {c.thickness_m!r}")
    _check_range(c.bottom_m, "canopy.bottom_m")
    _check_range(c.top_m, "canopy.top_m")
    if c.top_m[0] <= c.bottom_m[1]:
        raise InvalidWorld(f"canopy.top_m {c.top_m!r} must lie above canopy.bottom_m {c.bottom_m!r}")
    _check_pos(c.correlation_m, "canopy.correlation_m")
    if c.correlation_m < MIN_STATION_M:
        raise InvalidWorld(f"canopy.correlation_m {c.correlation_m:g} is under the limit of {MIN_STATION_M:g} m")
    if not 0.0 <= c.porosity < 1.0:
        raise InvalidWorld(f"canopy.porosity must be in [0, 1), got {c.porosity!r}")
    _check_pos(c.relief_m, "canopy.relief_m", allow_zero=True)
    _check_pos(c.station_m, "canopy.station_m")
    if c.station_m < MIN_STATION_M:
        raise InvalidWorld(f"canopy.station_m {c.station_m:g} is under the limit of {MIN_STATION_M:g} m")
    p = spec.posts
    _check_pos(p.spacing_m, "posts.spacing_m")
    _check_pos(p.radius_m, "posts.radius_m")
    _check_pos(p.height_m, "posts.height_m")
    _check_pos(p.vine_spacing_m, "posts.vine_spacing_m", allow_zero=True)
    _check_pos(p.trunk_radius_m, "posts.trunk_radius_m")
    _check_pos(spec.headland_m, "headland_m", allow_zero=True)
    if not _known_soil(spec.soil):
        raise InvalidWorld(f"soil: unknown soil name {spec.soil!r}")
    for i, region in enumerate(spec.soil_regions):
        if not _known_soil(region.soil):
            raise InvalidWorld(f"soil_regions[{i}].soil: unknown soil name {region.soil!r}")
        _check_limit(len(region.polygon), MAX_VERTICES, f"soil_regions[{i}].polygon: the number of points")
        poly = np.asarray(region.polygon, dtype=np.float64)
        if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3 or not np.all(np.isfinite(poly)):
            raise InvalidWorld(f"soil_regions[{i}].polygon must be at least three finite [x, y] points")
        _check_points(poly, f"soil_regions[{i}].polygon")
    lines = []
    lengths = []
    for r, row in enumerate(spec.rows):
        pts = np.asarray(row.centerline, dtype=np.float64)
        where = f"rows[{r}].centerline"
        _check_limit(len(row.centerline), MAX_VERTICES, f"{where}: the number of points")
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise InvalidWorld(f"{where} must be a list of at least two [x, y] points")
        _check_points(pts, where)
        seg = np.hypot(*np.diff(pts, axis=0).T)
        if np.any(seg <= 1e-9):
            raise InvalidWorld(f"{where} has repeated consecutive points")
        _check_limit(float(seg.sum()), MAX_ROW_LENGTH_M, f"{where}: the row length (m)")
        if polyline_self_crosses(pts):
            raise InvalidWorld(f"{where} crosses itself")
        _check_folds(pts, where)
        length = float(seg.sum())
        if length < 2 * c.station_m:
            raise InvalidWorld(f"{where} is too short ({length:.3f} m)")
        for g, (g0, g1) in enumerate(row.gaps):
            if not (math.isfinite(g0) and math.isfinite(g1)) or g0 < 0 or g1 <= g0 or g1 > length:
                raise InvalidWorld(f"rows[{r}].gaps[{g}] must be 0 <= start < end <= row length {length:.2f}, "
                                   f"got {[g0, g1]!r}")
        lines.append(pts)
        lengths.append(length)
    _check_work(spec, lengths)
    # rows farther apart than the canopy thickness cannot cross or overlap: only close pairs are measured
    for a, b in _close_row_pairs(lines, c.thickness_m[1]):
        if polylines_cross(lines[a], lines[b]):
            raise InvalidWorld(f"rows[{a}].centerline and rows[{b}].centerline cross")
        gap = _min_distance(lines[a], lines[b])
        if gap < c.thickness_m[1]:
            raise InvalidWorld(f"rows[{a}] and rows[{b}] are {gap:.2f} m apart, less than the canopy thickness "
                               f"(canopy.thickness_m max {c.thickness_m[1]:g} m): their canopies would overlap")
    f = spec.follow
    if not 0 <= f.row < len(spec.rows):
        raise InvalidWorld(f"follow.row must index a row (0..{len(spec.rows) - 1}), got {f.row!r}")
    if f.face not in FACE_SIDES:
        raise InvalidWorld(f"follow.face must be 'left' or 'right', got {f.face!r}")
    _check_pos(f.distance_m, "follow.distance_m")


# --- JSON ---------------------------------------------------------------------------------------


def _get(obj: Mapping[str, Any], key: str, where: str, required: bool = True, default: Any = None) -> Any:
    if key not in obj:
        if required:
            raise InvalidWorld(f"{where}{key}: missing field")
        return default
    return obj[key]


def _num(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidWorld(f"{name} must be a number, got {value!r}")
    return float(value)


def _pair(value: Any, name: str) -> tuple[float, float]:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return (float(value), float(value))
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 2:
        raise InvalidWorld(f"{name} must be a number or a [min, max] pair, got {value!r}")
    return (_num(value[0], name), _num(value[1], name))


def _points(value: Any, name: str) -> tuple[tuple[float, float], ...]:
    if not isinstance(value, Sequence) or isinstance(value, str):
        raise InvalidWorld(f"{name} must be a list of [x, y] points")
    _check_limit(len(value), MAX_VERTICES, f"{name}: the number of points")
    out = []
    for i, p in enumerate(value):
        if not isinstance(p, Sequence) or isinstance(p, str) or len(p) != 2:
            raise InvalidWorld(f"{name}[{i}] must be an [x, y] pair, got {p!r}")
        out.append((_num(p[0], f"{name}[{i}]"), _num(p[1], f"{name}[{i}]")))
    return tuple(out)


def _list(value: Any, name: str) -> list[Any]:
    if not isinstance(value, list):
        raise InvalidWorld(f"{name} must be a list, got {value!r:.80}")
    _check_limit(len(value), MAX_VERTICES, f"{name}: the number of entries")
    return value


def _section(obj: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    value = obj.get(key, {})
    if not isinstance(value, Mapping):
        raise InvalidWorld(f"{key} must be an object")
    return value


def _rows_from(obj: Mapping[str, Any]) -> tuple[RowSpec, ...]:
    rows_raw = _get(obj, "rows", "")
    if not isinstance(rows_raw, list):
        raise InvalidWorld("rows must be a list of row objects")
    _check_limit(len(rows_raw), MAX_ROWS, "rows: the number of rows")
    rows = []
    for r, row in enumerate(rows_raw):
        where = f"rows[{r}]."
        if not isinstance(row, Mapping):
            raise InvalidWorld(f"rows[{r}] must be an object")
        name = str(row.get("name", f"row{r}"))
        centerline = _points(_get(row, "centerline", where), f"rows[{r}].centerline")
        gaps = tuple(_pair(g, f"rows[{r}].gaps[{i}]") for i, g in enumerate(_list(row.get("gaps", []),
                                                                                     f"rows[{r}].gaps")))
        rows.append(RowSpec(name, centerline, gaps))
    return tuple(rows)


def _canopy_from(obj: Mapping[str, Any]) -> CanopySpec:
    d = CanopySpec()
    c = _section(obj, "canopy")
    return CanopySpec(
        thickness_m=_pair(c.get("thickness_m", d.thickness_m), "canopy.thickness_m"),
        bottom_m=_pair(c.get("bottom_m", d.bottom_m), "canopy.bottom_m"),
        top_m=_pair(c.get("top_m", d.top_m), "canopy.top_m"),
        correlation_m=_num(c.get("correlation_m", d.correlation_m), "canopy.correlation_m"),
        porosity=_num(c.get("porosity", d.porosity), "canopy.porosity"),
        relief_m=_num(c.get("relief_m", d.relief_m), "canopy.relief_m"),
        station_m=_num(c.get("station_m", d.station_m), "canopy.station_m"),
    )


def _posts_from(obj: Mapping[str, Any]) -> PostSpec:
    dp = PostSpec()
    p = _section(obj, "posts")
    end_posts = p.get("end_posts", dp.end_posts)
    if not isinstance(end_posts, bool):
        raise InvalidWorld(f"posts.end_posts must be true or false, got {end_posts!r}")
    return PostSpec(**{k: _num(p.get(k, getattr(dp, k)), f"posts.{k}") for k in
                       ("spacing_m", "radius_m", "height_m", "vine_spacing_m", "trunk_radius_m")},
                    end_posts=end_posts)


def _ground_from(obj: Mapping[str, Any]) -> tuple[str, tuple[SoilRegion, ...]]:
    g = _section(obj, "ground")
    soil = g.get("soil", "firm")
    if not isinstance(soil, str):
        raise InvalidWorld(f"ground.soil must be a soil name, got {soil!r}")
    regions = []
    for i, reg in enumerate(_list(g.get("soil_regions", []), "ground.soil_regions")):
        if not isinstance(reg, Mapping):
            raise InvalidWorld(f"ground.soil_regions[{i}] must be an object")
        name = _get(reg, "soil", f"ground.soil_regions[{i}].")
        if not isinstance(name, str):
            raise InvalidWorld(f"ground.soil_regions[{i}].soil must be a soil name")
        regions.append(SoilRegion(name, _points(_get(reg, "polygon", f"ground.soil_regions[{i}]."),
                                                f"ground.soil_regions[{i}].polygon")))
    return soil, tuple(regions)


def _follow_from(obj: Mapping[str, Any]) -> FollowSpec:
    fo = _section(obj, "follow")
    df = FollowSpec()
    row_idx = fo.get("row", df.row)
    if isinstance(row_idx, bool) or not isinstance(row_idx, int):
        raise InvalidWorld(f"follow.row must be an integer, got {row_idx!r}")
    return FollowSpec(row=row_idx, face=str(fo.get("face", df.face)),
                      distance_m=_num(fo.get("distance_m", df.distance_m), "follow.distance_m"))


def spec_from_dict(obj: Any) -> WorldSpec:
    """Parse and validate a world description (the JSON object of docs/world-format.md)."""
    if not isinstance(obj, Mapping):
        raise InvalidWorld("a world file must hold one JSON object")
    fmt = obj.get("format", FORMAT_NAME)
    if fmt != FORMAT_NAME:
        raise InvalidWorld(f"format must be {FORMAT_NAME!r}, got {fmt!r}")
    version = _get(obj, "version", "")
    if isinstance(version, bool) or version != FORMAT_VERSION:
        raise InvalidWorld(f"version: unsupported world format version {version!r} (expected {FORMAT_VERSION})")
    seed = _get(obj, "seed", "")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InvalidWorld(f"seed must be a non-negative integer, got {seed!r}")
    rows = _rows_from(obj)
    canopy = _canopy_from(obj)
    posts = _posts_from(obj)
    soil, regions = _ground_from(obj)
    follow = _follow_from(obj)
    faults_raw = _list(obj.get("faults", []), "faults")
    _check_limit(len(faults_raw), MAX_FAULTS, "faults: the number of faults")
    faults = tuple(fault_from_dict(f, f"faults[{i}]") for i, f in enumerate(faults_raw))
    spec = WorldSpec(seed=seed, rows=rows, canopy=canopy, posts=posts, soil=soil, soil_regions=regions,
                     headland_m=_num(obj.get("headland_m", 6.0), "headland_m"), follow=follow,
                     name=str(obj.get("name", "world")), faults=faults)
    try:
        validate_spec(spec)
    except InvalidWorld as exc:
        # name the field with the ground. prefix the file uses
        msg = str(exc)
        if msg.startswith("soil_regions") or msg.startswith("soil:"):
            msg = "ground." + msg
        raise InvalidWorld(msg) from None
    return spec


def spec_to_dict(spec: WorldSpec) -> dict[str, Any]:
    c, p, f = spec.canopy, spec.posts, spec.follow
    return {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "name": spec.name,
        "seed": spec.seed,
        "rows": [
            {"name": r.name, "centerline": [list(pt) for pt in r.centerline], "gaps": [list(g) for g in r.gaps]}
            for r in spec.rows
        ],
        "canopy": {
            "thickness_m": list(c.thickness_m),
            "bottom_m": list(c.bottom_m),
            "top_m": list(c.top_m),
            "correlation_m": c.correlation_m,
            "porosity": c.porosity,
            "relief_m": c.relief_m,
            "station_m": c.station_m,
        },
        "posts": {
            "spacing_m": p.spacing_m,
            "radius_m": p.radius_m,
            "height_m": p.height_m,
            "vine_spacing_m": p.vine_spacing_m,
            "trunk_radius_m": p.trunk_radius_m,
            "end_posts": p.end_posts,
        },
        "ground": {
            "soil": spec.soil,
            "soil_regions": [{"soil": r.soil, "polygon": [list(pt) for pt in r.polygon]} for r in spec.soil_regions],
        },
        "headland_m": spec.headland_m,
        "follow": {"row": f.row, "face": f.face, "distance_m": f.distance_m},
        **({"faults": [fault_to_dict(x) for x in spec.faults]} if spec.faults else {}),
    }


def world_to_json(world: World) -> dict[str, Any]:
    """The world's spec plus what was built from it: each canopy face polyline and the followed face.

    The ``faces`` and ``followed`` keys are output only; :func:`load_world` ignores them.
    """
    out = spec_to_dict(world.spec)
    out["faces"] = [
        {
            "name": f.name,
            "row": f.row,
            "side": f.side,
            "polyline": np.round(f.xy, 4).tolist(),
            "s_m": np.round(f.s_m, 4).tolist(),
            "bottom_m": np.round(f.bottom_m, 4).tolist(),
            "top_m": np.round(f.top_m, 4).tolist(),
            "present": f.present.tolist(),
        }
        for f in world.faces
    ]
    fo = world.spec.follow
    out["followed"] = {
        "face": world.followed_face.name,
        "row": fo.row,
        "side": fo.face,
        "distance_m": fo.distance_m,
        "direction": "start_to_end" if fo.face == "left" else "end_to_start",
    }
    out["posts_xy_r_h"] = np.round(world.posts, 4).tolist()
    return out


def load_world(path: str | Path) -> World:
    """Read, validate and build a world file (JSON)."""
    p = Path(path)
    data = read_regular_file(p, MAX_WORLD_FILE_BYTES, "world file", InvalidWorld)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InvalidWorld(f"{p} is not a world file: not a text (JSON) file") from None
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidWorld(f"{p} is not valid JSON: {exc.msg} at line {exc.lineno}") from None
    except RecursionError:
        raise InvalidWorld(f"{p} is not a world file: JSON nested too deeply") from None
    return World.from_spec(spec_from_dict(obj))


# --- generators ---------------------------------------------------------------------------------


def block_spec(
    seed: int = 0,
    rows: int = 4,
    spacing_m: float = 2.5,
    length_m: float = 30.0,
    curvature_m: float = 0.0,
    gaps: Sequence[Sequence[tuple[float, float]]] | None = None,
    canopy: CanopySpec | None = None,
    follow: FollowSpec | None = None,
    soil: str = "firm",
    name: str = "block",
) -> WorldSpec:
    """A block of parallel rows along +x, ``spacing_m`` apart in y (row 0 at y = 0).

    ``curvature_m`` bends every row sideways by that amplitude (half a sine
    over the row length; 0 for straight rows).
    """
    if rows < 1:
        raise InvalidWorld(f"rows must be >= 1, got {rows}")
    for value, nm in ((spacing_m, "spacing_m"), (length_m, "length_m")):
        _check_pos(value, nm)
    specs = []
    n = max(2, int(length_m / 0.5) + 1) if curvature_m else 2
    x = np.linspace(0.0, length_m, n)
    bend = curvature_m * np.sin(math.pi * x / length_m) if curvature_m else np.zeros_like(x)
    for r in range(rows):
        pts = tuple((float(xi), float(r * spacing_m + bi)) for xi, bi in zip(x, bend, strict=True))
        row_gaps = tuple(tuple(g) for g in gaps[r]) if gaps is not None and r < len(gaps) else ()
        specs.append(RowSpec(f"row{r}", pts, row_gaps))  # type: ignore[arg-type]
    return WorldSpec(seed=seed, rows=tuple(specs), canopy=canopy or CanopySpec(), soil=soil,
                     follow=follow or FollowSpec(), name=name)


SoilLookup = Callable[[float, float], str]
