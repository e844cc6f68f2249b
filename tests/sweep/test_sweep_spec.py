"""Sweep specs: grid and random expansion, stable run identities, dotted config fields, every bad input refused."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import pytest

from vinerow.errors import ConfigError, InputError
from vinerow.pipeline import PipelineConfig
from vinerow.sim.camera import CameraConfig
from vinerow.sweep import expand, load_spec, parse_spec, run_id
from vinerow.sweep.overrides import apply_overrides, check_override


def test_grid_is_every_combination_with_every_seed() -> None:
    spec = parse_spec({"seeds": [0, 1, 2, 3], "parameters": {
        "scenario": ["straight", "curved"], "camera.dropout": [0.01, 0.1, 0.3], "max_time_s": 2}})
    runs = expand(spec)
    assert len(runs) == 2 * 3 * 4
    assert len({r.id for r in runs}) == len(runs)
    combos = {(r.params["scenario"], r.params["camera.dropout"], r.params["seed"]) for r in runs}
    assert len(combos) == 24
    assert all(r.params["max_time_s"] == 2.0 and isinstance(r.params["max_time_s"], float) for r in runs)
    assert [r.params["seed"] for r in runs[:4]] == [0, 1, 2, 3]  # seeds vary fastest


def test_run_id_is_sha256_of_canonical_json_independent_of_key_order() -> None:
    expected = hashlib.sha256(b'{"scenario":"straight","seed":0}').hexdigest()[:16]
    assert run_id({"scenario": "straight", "seed": 0}) == expected
    assert run_id({"seed": 0, "scenario": "straight"}) == expected
    assert run_id({"scenario": "straight", "seed": 1}) != expected


def test_expansion_is_the_same_every_time() -> None:
    obj = {"mode": "random", "samples": 5, "draw_seed": 7, "seeds": {"start": 3, "count": 2},
           "parameters": {"scenario": "straight", "speed_mps": {"uniform": [0.2, 0.6]},
                          "camera.width_px": {"integers": [100, 200]},
                          "camera.subpixel_px": {"log_uniform": [0.01, 1.0]},
                          "controller": ["thesis", "tracking"]}}
    a, b = expand(parse_spec(obj)), expand(parse_spec(dict(obj)))
    assert [r.id for r in a] == [r.id for r in b]
    assert len(a) == 10
    assert {r.params["seed"] for r in a} == {3, 4}
    for r in a:
        assert 0.2 <= r.params["speed_mps"] < 0.6
        assert isinstance(r.params["camera.width_px"], int)
        assert 100 <= r.params["camera.width_px"] <= 200
        assert 0.01 <= r.params["camera.subpixel_px"] <= 1.0
        assert r.params["controller"] in ("thesis", "tracking")
    other = expand(parse_spec({**obj, "draw_seed": 8}))
    assert [r.id for r in other] != [r.id for r in a]


def test_a_wrapped_list_is_one_tuple_value() -> None:
    runs = expand(parse_spec({"parameters": {"world.canopy.thickness_m": [[0.3, 0.5]]}}))
    assert len(runs) == 1
    assert runs[0].params["world.canopy.thickness_m"] == (0.3, 0.5)


def test_nested_override_replaces_one_field() -> None:
    cfg = apply_overrides(PipelineConfig(), {"pipeline.plane.crop.x_m": [-1, 1], "pipeline.tracking.speed_mps": 0.3},
                          "pipeline")
    assert cfg.plane.crop.x_m == (-1.0, 1.0)
    assert cfg.tracking.speed_mps == 0.3
    assert cfg.plane.crop.z_m == PipelineConfig().plane.crop.z_m
    assert apply_overrides(CameraConfig(), {"camera.sunlight": True}, "camera").sunlight is True
    assert check_override("pipeline.min_coverage", None) is None  # an optional field takes null


BAD: list[tuple[dict[str, Any], type[Exception], str]] = [
    ({"parameters": {"camera.nope": 1}}, ConfigError, "CameraConfig has no field 'nope'"),
    ({"parameters": {"pipeline.tracking.nope": 1}}, ConfigError, "TrackingConfig has no field 'nope'"),
    ({"parameters": {"camera.dropout": "much"}}, ConfigError, "must be float"),
    ({"parameters": {"camera.dropout": True}}, ConfigError, "must be float"),
    ({"parameters": {"camera.width_px": 2.5}}, ConfigError, "must be int"),
    ({"parameters": {"pipeline.plane.crop.x_m": [[1, 2, 3]]}}, ConfigError, "list of 2 values"),
    ({"parameters": {"pipeline.tracking": 1}}, ConfigError, "is a section"),
    ({"parameters": {"pipeline.filter.x": 1}}, ConfigError, "is not a section"),
    ({"parameters": {"loop.camera.dropout": 0.1}}, ConfigError, "use camera.*"),
    ({"parameters": {"gripper.force": 1}}, ConfigError, "ROOT one of"),
    ({"parameters": {"spead_mps": 0.5}}, ConfigError, "unknown parameter 'spead_mps'"),
    ({"parameters": {"scenario": []}}, ConfigError, "empty"),
    ({"parameters": {"scenario": "moon"}}, ConfigError, "scenario must be one of"),
    ({"parameters": {"controller": "pid"}}, ConfigError, "controller must be one of"),
    ({"parameters": {"speed_mps": -1}}, ConfigError, "speed_mps must be"),
    ({"parameters": {"pipeline.min_inliers": 1}}, ConfigError, "min_inliers must be an integer >= 3"),
    ({"parameters": {"loop.odometry": "gps"}}, ConfigError, "odometry"),
    ({"parameters": {"world.canopy.porosity": 3.0}}, ConfigError, "porosity"),
    ({"parameters": {"world.rows": 2}}, ConfigError, "cannot be swept"),
    ({"parameters": {"speed_mps": {"uniform": [0.2, 0.6]}}}, ConfigError, "needs mode: random"),
    ({"mode": "random", "parameters": {"speed_mps": {"uniform": [0.6, 0.2]}}}, ConfigError, "low < high"),
    ({"mode": "random", "parameters": {"speed_mps": {"normal": [0.6, 0.2]}}}, ConfigError, "a distribution is"),
    ({"mode": "random", "parameters": {"camera.width_px": {"uniform": [10, 20]}}}, ConfigError, "must be int"),
    ({"seeds": [], "parameters": {"scenario": "straight"}}, ConfigError, "seeds is empty"),
    ({"seeds": [1, 1], "parameters": {"scenario": "straight"}}, ConfigError, "repeated"),
    ({"seeds": [-1], "parameters": {"scenario": "straight"}}, ConfigError, "seeds[0]"),
    ({"parameters": {"scenario": "straight", "seed": 1}}, ConfigError, "top-level 'seeds'"),
    ({"parameters": {}}, ConfigError, "non-empty 'parameters'"),
    ({"params": {"scenario": "straight"}}, ConfigError, "unknown sweep spec key"),
    ({"samples": 3, "parameters": {"scenario": "straight"}}, ConfigError, "'samples' is for mode: random"),
    ({"mode": "lhs", "parameters": {"scenario": "straight"}}, ConfigError, "mode must be one of"),
    ({"parameters": {"world_file": "no-such-world.json"}}, InputError, "no such file"),
    ({"parameters": {"block.rows": 0}}, ConfigError, "block.rows must be"),
    ({"parameters": {"block.length_m": "long"}}, ConfigError, "block.length_m must be"),
    ({"parameters": {"block.gaps": [[[1, 2]]]}}, ConfigError, "unknown world family field"),
    ({"parameters": {"block.soil": "lava"}}, ConfigError, "the world of block.soil"),
    ({"parameters": {"controller+filter": [["thesis"]]}}, ConfigError, "a list of 2 values"),
    ({"parameters": {"controller+filter": "thesis"}}, ConfigError, "a tied axis is a non-empty list"),
    ({"parameters": {"controller+filter": [["thesis", "kalman"]]}}, ConfigError, "filter must be one of"),
    ({"parameters": {"controller+controller": [["thesis", "thesis"]]}}, ConfigError, "different parameters"),
    ({"parameters": {"controller+filter": [["thesis", "cv"]], "filter": "cv"}}, ConfigError, "given twice"),
]


@pytest.mark.parametrize(("obj", "error", "text"), BAD)
def test_bad_spec_is_refused_with_a_clear_error(obj: dict[str, Any], error: type[Exception], text: str) -> None:
    with pytest.raises(error) as info:
        parse_spec(obj, base_dir=Path("."))
    assert text in str(info.value)
    assert "\n" not in str(info.value)


def test_not_a_mapping_is_refused() -> None:
    with pytest.raises(ConfigError, match="a sweep spec is a mapping"):
        parse_spec(["straight"])


def test_world_file_is_relative_to_the_spec(tmp_path: Path) -> None:
    import json

    from vinerow.sim.world import block_spec, spec_to_dict

    (tmp_path / "w.json").write_text(json.dumps(spec_to_dict(block_spec(seed=3, rows=2))))
    spec_path = tmp_path / "spec.yaml"
    spec_path.write_text("parameters:\n  world_file: w.json\n  world.follow.distance_m: [0.5, 0.7]\n")
    runs = expand(load_spec(spec_path))
    assert [r.params["world_file"] for r in runs] == [str((tmp_path / "w.json").resolve())] * 2
    (tmp_path / "bad.json").write_text("{")
    spec_path.write_text("parameters:\n  world_file: bad.json\n")
    with pytest.raises(InputError, match="not valid JSON"):
        load_spec(spec_path)


@pytest.mark.parametrize(("content", "text"), [
    (b"parameters: [\n", "not valid YAML at line"),
    (b"\xff\xfe\x00binary", "not a text"),
])
def test_unreadable_spec_file(tmp_path: Path, content: bytes, text: str) -> None:
    path = tmp_path / "spec.yaml"
    path.write_bytes(content)
    with pytest.raises(InputError, match=text):
        load_spec(path)
    with pytest.raises(InputError, match="cannot read"):
        load_spec(tmp_path / "missing.yaml")


def test_a_world_family_generates_the_block_with_the_runs_seed() -> None:
    from vinerow.sim.world import block_spec
    from vinerow.sweep.family import base_world_spec

    runs = expand(parse_spec({"seeds": [4], "parameters": {
        "scenario": "block", "block.rows": [2, 3], "block.curvature_m": 0.5, "world.follow.distance_m": 0.7}}))
    assert [r.params["block.rows"] for r in runs] == [2, 3]
    spec = base_world_spec(runs[1].params, 4)
    assert spec == block_spec(seed=4, rows=3, curvature_m=0.5, name="block")


def test_a_tied_axis_sets_its_parameters_together() -> None:
    obj = {"seeds": [0, 1], "parameters": {"scenario": ["straight", "curved"],
                                           "controller+filter": [["thesis", "thesis"], ["tracking", "cv"]]}}
    runs = expand(parse_spec(obj))
    pairs = {(r.params["controller"], r.params["filter"]) for r in runs}
    assert pairs == {("thesis", "thesis"), ("tracking", "cv")}
    assert len(runs) == 2 * 2 * 2
    assert all("controller+filter" not in r.params for r in runs)
    drawn = expand(parse_spec({**obj, "mode": "random", "samples": 6}))
    assert {(r.params["controller"], r.params["filter"]) for r in drawn} <= pairs
