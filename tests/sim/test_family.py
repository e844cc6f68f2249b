"""The world family: every drawn vineyard is a valid world within the documented ranges, reproducible by seed."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.errors import ConfigError
from vinerow.sim.camera import CameraConfig
from vinerow.sim.family import DrawnVineyard, FamilyRanges, draw_block, draw_vineyard
from vinerow.sim.scenarios import SCENARIOS, run_scenario
from vinerow.sim.world import World, spec_from_dict, spec_to_dict, validate_spec

SEEDS = st.integers(min_value=0, max_value=2**32 - 1)
TOL = 1e-9


def _rows(d: DrawnVineyard) -> list[np.ndarray]:
    return [np.asarray(r.centerline, dtype=np.float64) for r in d.spec.rows]


def _block_frame(d: DrawnVineyard, xy: np.ndarray) -> np.ndarray:
    c, s = math.cos(d.heading_rad), math.sin(d.heading_rad)
    p = xy - np.asarray(d.origin)
    return np.column_stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1]])


def _distance_to(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    a, ab = line[:-1], np.diff(line, axis=0)
    u = np.clip(((points[:, None, :] - a) * ab).sum(axis=2) / (ab * ab).sum(axis=1), 0.0, 1.0)
    foot = a + u[:, :, None] * ab
    return np.asarray(np.min(np.linalg.norm(points[:, None, :] - foot, axis=2), axis=1))


def _length(xy: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))


@settings(max_examples=20, deadline=None)
@given(SEEDS)
def test_every_drawn_world_is_valid_and_within_the_ranges(seed: int) -> None:
    d = draw_block(seed)
    rg, spec = d.ranges, d.spec
    validate_spec(spec)
    assert spec_from_dict(spec_to_dict(spec)) == spec  # a valid world file too
    assert rg.rows[0] <= len(spec.rows) <= rg.rows[1]
    assert rg.spacing_m[0] <= d.spacing_m <= rg.spacing_m[1]
    assert rg.porosity[0] <= spec.canopy.porosity <= rg.porosity[1]
    for name in ("thickness_m", "bottom_m"):
        lo, hi = getattr(spec.canopy, name)
        assert getattr(rg, name)[0] <= lo <= hi <= getattr(rg, name)[1]
    assert rg.headland_m[0] <= spec.headland_m <= rg.headland_m[1]
    assert rg.post_spacing_m[0] <= spec.posts.spacing_m <= rg.post_spacing_m[1]
    for xy, row in zip(_rows(d), spec.rows, strict=True):
        length = _length(xy)
        assert rg.length_m[0] - TOL <= length <= rg.length_m[1] + TOL
        assert rg.gaps_per_row[0] <= len(row.gaps) or length < 2 * rg.gap_clear_m + rg.gap_m[0] * rg.gaps_per_row[0]
        assert len(row.gaps) <= rg.gaps_per_row[1]
        ends = [rg.gap_clear_m - 1e-3]
        for g0, g1 in row.gaps:
            assert rg.gap_m[0] - 2e-3 <= g1 - g0 <= rg.gap_m[1] + 2e-3
            assert g0 >= ends[-1]  # clear of the row start and of the last gap
            ends.append(g1 + rg.gap_clear_m - 1e-3)
        assert ends[-1] <= length + 1e-3  # clear of the row end
        # curvature: the turning angle over the distance at each vertex (segments of at least a centimetre)
        seg = np.diff(xy, axis=0)
        keep = np.hypot(*seg.T) > 0.01
        seg = seg[keep]
        turn = np.abs(np.diff(np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))))
        mean_len = 0.5 * (np.hypot(*seg[1:].T) + np.hypot(*seg[:-1].T))
        assert np.all(turn / mean_len <= 1.0 / rg.min_radius_m * 1.03)
        if not d.curved:
            assert np.max(_distance_to(xy, xy[[0, -1]])) <= rg.bend_m + TOL


@settings(max_examples=15, deadline=None)
@given(SEEDS)
def test_neighbouring_rows_are_spacing_plus_minus_the_irregularity_apart(seed: int) -> None:
    d = draw_block(seed)
    rg = d.ranges
    rows = _rows(d)
    for a, b in itertools.pairwise(rows):
        ua, pb = _block_frame(d, a)[:, 0], _block_frame(d, b)
        # the points of the next row beside this one (not past its ends, where the distance is to an end point)
        inner = b[(pb[:, 0] > ua.min() + 3.0) & (pb[:, 0] < ua.max() - 3.0)]
        dist = _distance_to(inner, a)
        # across the block for a bent one: the perpendicular distance is at least cos(slope) > 0.99 of it
        assert np.all(dist >= 0.99 * (d.spacing_m - rg.irregularity_m) - 0.01)
        assert np.all(dist <= d.spacing_m + rg.irregularity_m + 0.01)


def test_the_same_seed_gives_the_same_world_and_others_differ() -> None:
    assert draw_vineyard(5) == draw_vineyard(5)
    assert draw_vineyard(5) != draw_vineyard(6)
    assert draw_vineyard(np.random.default_rng(3)) == draw_vineyard(np.random.default_rng(3))
    assert SCENARIOS["random"].world(9) == draw_vineyard(9)


def test_the_family_holds_bent_and_curved_blocks_of_all_headings() -> None:
    drawn = [draw_block(seed) for seed in range(40)]
    assert {d.curved for d in drawn} == {True, False}
    assert min(d.heading_rad for d in drawn) < -2.0
    assert max(d.heading_rad for d in drawn) > 2.0
    assert any(len(r.gaps) for d in drawn for r in d.spec.rows)


def test_narrow_ranges_are_kept() -> None:
    rg = FamilyRanges(rows=(3, 3), spacing_m=(2.5, 2.5), irregularity_m=0.0, length_m=(20.0, 24.0), bend_m=0.0,
                      curved_fraction=0.0, gaps_per_row=(0, 0), headland_m=(4.0, 4.0))
    d = draw_block(1, rg)
    assert len(d.spec.rows) == 3
    assert d.spec.headland_m == 4.0
    assert all(not r.gaps for r in d.spec.rows)
    rows = _rows(d)
    assert _distance_to(rows[1], rows[0]).max() == pytest.approx(2.5)


@pytest.mark.parametrize("seed", [-1, True, 1.5, "3"])
def test_a_bad_seed_is_refused(seed: object) -> None:
    with pytest.raises(ConfigError, match="seed"):
        draw_vineyard(seed)  # type: ignore[arg-type]


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"spacing_m": (3.0, 2.0)}, "spacing_m"),
    ({"porosity": (0.1, math.nan)}, "porosity"),
    ({"bend_m": -0.1}, "bend_m"),
    ({"min_radius_m": 0.0}, "min_radius_m"),
    ({"rows": (0, 2)}, "rows"),
    ({"curved_fraction": 1.5}, "curved_fraction"),
    ({"spacing_m": (0.8, 1.0)}, "canopies would overlap"),
    ({"length_m": (10.0, 12.0)}, "length_m"),
    ({"bottom_m": (0.5, 1.8)}, "bottom_m"),
])
def test_bad_ranges_are_refused(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        FamilyRanges(**kwargs)  # type: ignore[arg-type]


def test_a_short_run_on_a_drawn_world_follows_the_row() -> None:
    res = run_scenario("random", seed=3, max_time_s=8.0, camera=CameraConfig(width_px=320, height_px=240))
    assert res.metrics["scenario"] == "random"
    assert res.metrics["collisions"] == 0
    assert res.metrics["lateral_error_max_m"] < 0.1
    assert isinstance(res.world, World)
    assert res.world.spec == draw_vineyard(3)
