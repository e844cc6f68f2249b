"""World building, JSON round trip and validation of world files."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.errors import InvalidWorld
from vinerow.sim.world import (
    CanopySpec,
    World,
    block_spec,
    load_world,
    polyline_self_crosses,
    polylines_cross,
    spec_from_dict,
    spec_to_dict,
    world_to_json,
)


def _good() -> dict[str, Any]:
    return spec_to_dict(block_spec(seed=3))


def test_default_block_has_four_rows_2_5_m_apart_30_m_long() -> None:
    w = World.from_spec(block_spec(seed=0))
    assert len(w.spec.rows) == 4
    assert len(w.faces) == 8
    for r, cl in enumerate(w.centerlines):
        assert cl[0] == pytest.approx([0.0, 2.5 * r])
        assert cl[-1] == pytest.approx([30.0, 2.5 * r])
    # canopy thickness within the spec, faces on either side of the centreline
    for f in w.faces:
        assert np.all(f.thickness_m >= 0.3 - 1e-9)
        assert np.all(f.thickness_m <= 0.6 + 1e-9)
        assert np.all(f.top_m > f.bottom_m)
    left, right = w.face(0, "left"), w.face(0, "right")
    assert np.allclose(left.xy[:, 1] - right.xy[:, 1], left.thickness_m)
    # posts every 5 m on each row (7 per row) plus trunks
    posts = w.posts[w.posts[:, 2] >= 0.04 - 1e-9]
    assert len(posts) == 4 * 7
    assert sorted(set(np.round(posts[posts[:, 1] == 0.0][:, 0], 6))) == [0, 5, 10, 15, 20, 25, 30]


def test_same_seed_same_world_other_seed_other_world() -> None:
    a = World.from_spec(block_spec(seed=5))
    b = World.from_spec(block_spec(seed=5))
    c = World.from_spec(block_spec(seed=6))
    assert np.array_equal(a.faces[0].xy, b.faces[0].xy)
    assert np.array_equal(a.texture, b.texture)
    assert not np.array_equal(a.faces[0].xy, c.faces[0].xy)


def test_gaps_remove_vines_and_trunks() -> None:
    w = World.from_spec(block_spec(seed=0, gaps=[[(10.0, 12.0)]]))
    f = w.face(0, "left")
    mid = 0.5 * (f.s_m[1:] + f.s_m[:-1])
    assert not np.any(f.present[(mid > 10.05) & (mid < 11.95)])
    assert np.all(f.present[(mid < 9.9) | (mid > 12.1)])
    trunks = w.posts[(w.posts[:, 2] < 0.04) & (w.posts[:, 1] == 0.0)]
    assert not np.any((trunks[:, 0] > 10.0) & (trunks[:, 0] < 12.0))


def test_start_pose_is_at_the_followed_distance_with_the_face_on_the_right() -> None:
    w = World.from_spec(block_spec(seed=0))
    pose = w.start_pose(along_m=2.0)
    face = w.followed_face
    y_face = np.interp(2.0, face.s_m, face.xy[:, 1])
    assert pose.x_m == pytest.approx(2.0)
    assert pose.y_m - y_face == pytest.approx(0.6)
    assert pose.yaw_rad == pytest.approx(0.0)
    spec = spec_from_dict({**_good(), "follow": {"row": 1, "face": "right", "distance_m": 0.6}})
    w2 = World.from_spec(spec)
    p2 = w2.start_pose(along_m=2.0)
    assert abs(abs(p2.yaw_rad) - math.pi) < 1e-9  # drives from the row end back to its start
    assert p2.y_m < 2.5


def test_json_round_trip(tmp_path: Path) -> None:
    spec = block_spec(seed=11, curvature_m=1.5, gaps=[[(3.0, 4.0)], [], [(20.0, 22.5)]])
    path = tmp_path / "w.json"
    path.write_text(json.dumps(world_to_json(World.from_spec(spec))))
    again = load_world(path)
    assert again.spec == spec
    assert np.array_equal(again.faces[3].xy, World.from_spec(spec).faces[3].xy)


def test_world_json_lists_faces_and_the_followed_one() -> None:
    out = world_to_json(World.from_spec(block_spec(seed=1)))
    assert len(out["faces"]) == 8
    assert out["followed"] == {"face": "row0.left", "row": 0, "side": "left", "distance_m": 0.6,
                               "direction": "start_to_end"}
    assert len(out["faces"][0]["polyline"][0]) == 2


def test_curved_rows_are_curved_and_gently() -> None:
    w = World.from_spec(block_spec(seed=0, curvature_m=2.0))
    cl = w.centerlines[0]
    assert cl[:, 1].max() == pytest.approx(2.0, abs=0.01)


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d.pop("rows"), "rows"),
        (lambda d: d.pop("seed"), "seed"),
        (lambda d: d.pop("version"), "version"),
        (lambda d: d["rows"][1].pop("centerline"), "rows[1].centerline"),
        (lambda d: d["canopy"].__setitem__("thickness_m", [-0.3, 0.5]), "canopy.thickness_m"),
        (lambda d: d["posts"].__setitem__("radius_m", -0.04), "posts.radius_m"),
        (lambda d: d["posts"].__setitem__("spacing_m", 0), "posts.spacing_m"),
        (lambda d: d.__setitem__("headland_m", -1.0), "headland_m"),
        (lambda d: d["rows"][0].__setitem__("centerline", [[0, 0], [10, 0], [10, 5], [5, -5]]),
         "rows[0].centerline crosses itself"),
        (lambda d: d["rows"][0].__setitem__("centerline", [[0, 0], [30, 10]]), "cross"),
        (lambda d: d["rows"][1].__setitem__("centerline", [[0, 0.4], [30, 0.4]]), "canopies would overlap"),
        (lambda d: d["ground"].__setitem__("soil", "moon dust"), "ground.soil"),
        (lambda d: d["ground"].__setitem__("soil_regions", [{"soil": "cheese", "polygon": [[0, 0], [1, 0], [1, 1]]}]),
         "ground.soil_regions[0].soil"),
        (lambda d: d["rows"][0].__setitem__("gaps", [[5, 3]]), "rows[0].gaps[0]"),
        (lambda d: d["rows"][0].__setitem__("gaps", [[5, 40]]), "rows[0].gaps[0]"),
        (lambda d: d["follow"].__setitem__("face", "top"), "follow.face"),
        (lambda d: d["follow"].__setitem__("row", 9), "follow.row"),
        (lambda d: d["canopy"].__setitem__("porosity", 1.5), "canopy.porosity"),
        (lambda d: d["rows"][0].__setitem__("centerline", [[0, 0], [0, 0], [5, 0]]), "rows[0].centerline"),
        (lambda d: d["rows"][0].__setitem__("centerline", [[0, "a"], [5, 0]]), "rows[0].centerline[0]"),
        (lambda d: d.__setitem__("format", "gazebo"), "format"),
        (lambda d: d["canopy"].__setitem__("top_m", [0.2, 0.3]), "canopy.top_m"),
    ],
)
def test_bad_world_is_refused_naming_the_field(edit: Any, field: str) -> None:
    d = copy.deepcopy(_good())
    edit(d)
    with pytest.raises(InvalidWorld, match=field.replace("[", r"\[").replace("]", r"\]")):
        spec_from_dict(d)


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(InvalidWorld, match="cannot read"):
        load_world(tmp_path / "missing.json")
    p = tmp_path / "bad.json"
    p.write_text("{not json")
    with pytest.raises(InvalidWorld, match="not valid JSON"):
        load_world(p)
    p.write_text("[1, 2]")
    with pytest.raises(InvalidWorld, match="one JSON object"):
        load_world(p)


def test_known_soils_and_regions() -> None:
    d = _good()
    d["ground"] = {"soil": "sandy loam", "soil_regions": [{"soil": "lean clay",
                                                           "polygon": [[10, -2], [20, -2], [20, 10], [10, 10]]}]}
    w = World.from_spec(spec_from_dict(d))
    assert w.soil_at(5.0, 1.0) == "sandy loam"
    assert w.soil_at(15.0, 1.0) == "lean clay"


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31), thick=st.tuples(st.floats(0.1, 0.5), st.floats(0.0, 0.4)))
def test_faces_never_cross_and_keep_the_thickness(seed: int, thick: tuple[float, float]) -> None:
    lo, extra = thick
    spec = block_spec(seed=seed, rows=2, length_m=8.0, curvature_m=0.5,
                      canopy=CanopySpec(thickness_m=(lo, lo + extra)))
    w = World.from_spec(spec)
    left, right = w.face(0, "left"), w.face(0, "right")
    gap = np.hypot(*(left.xy - right.xy).T)
    assert np.allclose(gap, left.thickness_m, rtol=1e-9, atol=1e-9)
    assert np.all(left.thickness_m >= lo - 1e-9)
    assert np.all(left.thickness_m <= lo + extra + 1e-9)


def test_shipped_example_world_loads() -> None:
    from importlib.resources import files

    path = files("vinerow.sim.scenarios") / "example_world.json"
    w = load_world(Path(str(path)))
    assert len(w.faces) == 6
    assert w.soil_at(15.0, 1.0) == "sandy loam"
    assert not w.face(0, "left").present.all()  # the gap


def test_end_posts_can_be_left_out() -> None:
    from dataclasses import replace

    from vinerow.sim.world import PostSpec

    w = World.from_spec(replace(block_spec(seed=0, rows=1, length_m=20.0), posts=PostSpec(end_posts=False)))
    posts = w.posts[w.posts[:, 2] >= 0.04 - 1e-9]
    assert sorted(np.round(posts[:, 0], 6)) == [5.0, 10.0, 15.0]
    d = _good()
    d["posts"]["end_posts"] = "no"
    with pytest.raises(InvalidWorld, match=r"posts\.end_posts"):
        spec_from_dict(d)


def test_binary_world_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "noise.json"
    path.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(InvalidWorld, match="not a text"):
        load_world(path)


# ---- reliability: nonsense refused in one line, limits checked before the work, loading near-linear ----------

@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda d: d.__setitem__("version", True), "version"),
        (lambda d: d["rows"][0].__setitem__("gaps", None), r"rows\[0\].gaps must be a list, got None"),  # bench/fuzz.py
        (lambda d: d["ground"].__setitem__("soil_regions", 0.5), "ground.soil_regions must be a list"),
        (lambda d: d["rows"][0].__setitem__("centerline", [[0, 0], [30, 0], [10, 0]]), "turns back at point 1"),
        (lambda d: d["rows"][0].__setitem__("centerline", [[0, 0], [1e300, 0]]), "coordinate of 1e\\+300 is over"),
        (lambda d: d["rows"][0].__setitem__("centerline", [[0, 0], [2e4, 0]]), "row length"),
        (lambda d: d["canopy"].__setitem__("station_m", 1e-9), "canopy.station_m 1e-09 is under the limit"),
        (lambda d: d["posts"].__setitem__("vine_spacing_m", 1e-9), "posts and trunks"),
        (lambda d: d["posts"].__setitem__("spacing_m", 1e-9), "posts and trunks"),
        (lambda d: d.__setitem__("rows", [{"centerline": [[0, 0], [1, 0]]}] * 2000), "number of rows 2000"),
        (lambda d: d["rows"][0].__setitem__("centerline", [[0.01 * i, 0] for i in range(200_001)]),
         "number of points 200001"),
    ],
)
def test_nonsense_and_limits_refused(change: Any, match: str) -> None:
    d = _good()
    change(d)
    with pytest.raises(InvalidWorld, match=match):
        spec_from_dict(d)


def test_deep_nesting_and_devices_refused(tmp_path: Path) -> None:
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000)
    with pytest.raises(InvalidWorld, match="nested too deeply"):
        load_world(deep)
    with pytest.raises(InvalidWorld, match="not a regular file"):
        load_world("/dev/zero")


def test_a_right_angle_corner_is_still_a_row() -> None:
    d = _good()
    d["rows"] = [{"name": "L", "centerline": [[0, 0], [20, 0], [20, 20]]}]
    d["follow"] = {"row": 0, "face": "left", "distance_m": 0.6}
    assert len(spec_from_dict(d).rows) == 1


def test_close_rows_still_checked_and_many_vertices_validate() -> None:
    d = _good()
    d["rows"][1]["centerline"] = [[0, 0.3], [30, 0.3]]
    with pytest.raises(InvalidWorld, match=r"rows\[0\] and rows\[1\] are 0.30 m apart"):
        spec_from_dict(d)
    x = np.linspace(0.0, 300.0, 50_000)  # a long wavy row: the crossing check is a sweep, not all pairs
    d = _good()
    d["rows"] = [{"name": "w", "centerline": np.column_stack([x, 0.3 * np.sin(x / 7.0)]).tolist()}]
    d["follow"] = {"row": 0, "face": "left", "distance_m": 0.6}
    assert len(spec_from_dict(d).rows[0].centerline) == 50_000


@given(st.lists(st.tuples(st.integers(-12, 12), st.integers(-12, 12)), min_size=2, max_size=12))
@settings(max_examples=60, deadline=None)
def test_sweep_crossing_matches_all_pairs(points: list[tuple[int, int]]) -> None:
    from vinerow.sim.world import _seg_intersect

    # points on a 0.5 m grid: the orientation products are exact, so touching is touching for both checks
    pts = 0.5 * np.asarray(points, dtype=np.float64)
    n = len(pts) - 1
    brute = any(_seg_intersect(pts[i], pts[i + 1], pts[j], pts[j + 1]) for i in range(n) for j in range(i + 2, n))
    assert polyline_self_crosses(pts) == brute
    half = len(pts) // 2
    a, b = pts[: half + 1], pts[half:] + 0.25
    brute_ab = any(_seg_intersect(a[i], a[i + 1], b[j], b[j + 1]) for i in range(len(a) - 1) for j in range(len(b) - 1))
    assert polylines_cross(a, b) == brute_ab
