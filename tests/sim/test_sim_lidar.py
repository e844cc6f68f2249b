"""The 2D laser against the world."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vinerow.errors import ConfigError
from vinerow.records import Pose2D
from vinerow.sim.lidar import Lidar, LidarConfig
from vinerow.sim.world import CanopySpec, PostSpec, World, block_spec

FLAT = CanopySpec(thickness_m=(0.4, 0.4), bottom_m=(0.5, 0.5), top_m=(1.8, 1.8), porosity=0.0, relief_m=0.0)


def _world() -> World:
    spec = block_spec(seed=0, rows=2, length_m=20.0, canopy=FLAT)
    return World.from_spec(type(spec)(**{**spec.__dict__, "posts": PostSpec(spacing_m=100.0, vine_spacing_m=0.0)}))


def test_thesis_hokuyo_defaults() -> None:
    c = LidarConfig()
    assert c.beams == 720
    assert c.angle_max_rad - c.angle_min_rad == pytest.approx(math.pi)
    assert len(c.angles_rad) == 720


def test_ranges_to_the_canopy_walls() -> None:
    w = _world()
    lidar = Lidar()
    pose = Pose2D(10.0, 1.0, 0.0)  # between row 0 (face at y = 0.2) and row 1 (face at y = 2.3)
    r = lidar.scan(w, pose)
    a = lidar.config.angles_rad
    right = int(np.argmin(np.abs(a + math.pi / 2)))
    left = int(np.argmin(np.abs(a - math.pi / 2)))
    assert r[right] == pytest.approx(0.8, abs=1e-6)
    assert r[left] == pytest.approx(1.3, abs=1e-6)
    # a beam at angle a to the right wall: range = 0.8 / sin(-a)
    k = int(np.argmin(np.abs(a + math.radians(40))))
    assert r[k] == pytest.approx(0.8 / math.sin(-a[k]), rel=1e-6)
    ahead = int(np.argmin(np.abs(a)))
    assert math.isinf(r[ahead])  # the alley is open ahead within 30 m? the rows end at x = 20: nothing there


def test_below_the_canopy_the_laser_sees_nothing_but_posts() -> None:
    w = _world()
    low = Lidar(LidarConfig(height_m=0.3))
    r = low.scan(w, Pose2D(10.0, 1.0, 0.0))
    assert np.all(np.isinf(r))


def test_noise_and_determinism() -> None:
    w = _world()
    lidar = Lidar()
    a = lidar.scan(w, Pose2D(10.0, 1.0, 0.3), np.random.default_rng(1))
    b = lidar.scan(w, Pose2D(10.0, 1.0, 0.3), np.random.default_rng(1))
    clean = lidar.scan(w, Pose2D(10.0, 1.0, 0.3))
    assert np.array_equal(a, b)
    fin = np.isfinite(clean)
    assert np.std(a[fin] - clean[fin]) == pytest.approx(0.01, rel=0.2)


@pytest.mark.parametrize("kwargs", [{"beams": 0}, {"angle_min_rad": 1.0, "angle_max_rad": 0.0},
                                    {"range_min_m": 40.0}, {"height_m": 0.0}])
def test_bad_config(kwargs: dict[str, float]) -> None:
    with pytest.raises(ConfigError):
        LidarConfig(**kwargs)  # type: ignore[arg-type]
