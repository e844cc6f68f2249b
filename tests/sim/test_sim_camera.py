"""D435 model: geometry of the organized cloud, noise, dropouts, artefacts, crop band."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.config import CameraMount
from vinerow.errors import ConfigError
from vinerow.geometry import Transform, wall_from_plane
from vinerow.records import Plane, Pose2D
from vinerow.sim.camera import CameraConfig, CropHint, DepthCamera
from vinerow.sim.world import CanopySpec, PostSpec, World, block_spec

FLAT = CanopySpec(thickness_m=(0.4, 0.4), bottom_m=(0.3, 0.3), top_m=(2.5, 2.5), porosity=0.0, relief_m=0.0)
NO_POSTS = PostSpec(spacing_m=100.0, vine_spacing_m=0.0, end_posts=False)


def _flat_world() -> World:
    spec = block_spec(seed=0, rows=1, length_m=20.0, canopy=FLAT)
    return World.from_spec(type(spec)(**{**spec.__dict__, "posts": NO_POSTS}))


def _fit(points: np.ndarray) -> Plane:
    p = points.reshape(-1, 3).astype(np.float64)
    p = p[np.isfinite(p[:, 2])]
    c = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - c, full_matrices=False)
    n = vt[2]
    d = -float(n @ c)
    if d < 0:
        n, d = -n, -d
    return Plane(n, d, len(p), len(p), 0.0)


def test_cloud_shape_dtype_and_wall_distance() -> None:
    w = _flat_world()
    cam = DepthCamera()
    pose = Pose2D(10.0, 0.2 + 0.6, 0.0)  # face at y = 0.2, base_link 0.6 m from it
    cloud = cam.render(w, pose)
    assert cloud.shape == (480, 640, 3)
    assert cloud.dtype == np.float32
    # the camera is 0.29 m to the right of base_link: the face is 0.31 m in front of it
    centre = cloud[200:280, 300:340].reshape(-1, 3)
    assert np.allclose(centre[:, 2], 0.31, atol=1e-4)
    # pinhole: x = z * (u - cx) / fx
    u = 600
    assert cloud[240, u, 0] / cloud[240, u, 2] == pytest.approx((u + 0.5 - 320) / cam.config.fx_px, rel=1e-5)
    wall = wall_from_plane(_fit(cloud[100:380]), Transform.from_mount(CameraMount()), 0.0)
    assert wall.distance_m == pytest.approx(0.6, abs=1e-3)
    assert wall.heading_deg == pytest.approx(0.0, abs=0.05)


@pytest.mark.parametrize("yaw_deg", [-10.0, -4.0, 3.0, 8.0])
def test_heading_of_the_rendered_wall_is_the_robot_yaw(yaw_deg: float) -> None:
    w = _flat_world()
    cam = DepthCamera()
    pose = Pose2D(10.0, 0.8, math.radians(yaw_deg))
    cloud = cam.render(w, pose)
    wall = wall_from_plane(_fit(cloud[100:380]), Transform.from_mount(CameraMount()), 0.0)
    assert wall.heading_deg == pytest.approx(yaw_deg, abs=0.05)
    assert wall.distance_m == pytest.approx(0.6, abs=2e-3)


def test_ground_below_and_nothing_above() -> None:
    w = _flat_world()
    cam = DepthCamera()
    # looking away from the row: only ground below the horizon, nothing above
    cloud = cam.render(w, Pose2D(10.0, 0.8, math.pi))
    top = cloud[:230]
    assert np.all(np.isnan(top))
    v = 470
    z = cloud[v, 320, 2]
    assert z == pytest.approx(0.7 / cam.yn[v], rel=1e-4)  # ground: camera 0.7 m high
    assert cloud[v, 320, 1] == pytest.approx(0.7, rel=1e-4)  # y down = height of the camera


def test_min_range_gives_nan() -> None:
    w = _flat_world()
    cloud = DepthCamera().render(w, Pose2D(10.0, 0.2 + 0.29 + 0.1, 0.0))  # face 0.1 m from the camera
    assert np.all(np.isnan(cloud[200:280, 300:340, 2]))


def test_noise_grows_with_z_squared() -> None:
    w = _flat_world()
    cfg = CameraConfig(dropout=0.0, far_dropout=0.0, subpixel_px=0.5)
    cam = DepthCamera(cfg)
    stds = []
    for dist in (0.5, 1.5):
        cloud = cam.render(w, Pose2D(10.0, 0.2 + 0.29 + dist, 0.0), np.random.default_rng(1))
        z = cloud[150:330, 200:440, 2]
        stds.append(float(np.nanstd(z - dist)))
        assert float(np.nanmean(z - dist)) == pytest.approx(0.0, abs=3 * stds[-1] / math.sqrt(z.size) + 1e-6)
        assert stds[-1] == pytest.approx(cfg.sigma_coef_per_m * dist**2, rel=0.05)
    assert stds[1] / stds[0] == pytest.approx(9.0, rel=0.1)


def test_dropouts_speckle_and_sunlight() -> None:
    w = _flat_world()
    pose = Pose2D(10.0, 0.2 + 0.29 + 2.0, 0.0)
    base = DepthCamera(CameraConfig(dropout=0.2, far_dropout=0.0)).render(w, pose, np.random.default_rng(2))
    fill = np.isfinite(base[150:300, :, 2]).mean()
    assert fill == pytest.approx(0.8, abs=0.01)
    sun = DepthCamera(CameraConfig(sunlight=True)).render(w, pose, np.random.default_rng(2))
    clear = DepthCamera(CameraConfig()).render(w, pose, np.random.default_rng(2))
    assert np.isfinite(sun[..., 2]).mean() < np.isfinite(clear[..., 2]).mean() - 0.05
    assert np.nanmax(sun[..., 2]) <= 4.0 + 1e-6
    sp = DepthCamera(CameraConfig(speckle=0.01)).render(w, pose, np.random.default_rng(3))
    bad = np.abs(sp[150:300, :, 2] - 2.0) > 0.2
    assert bad.mean() == pytest.approx(0.01, abs=0.004)


def test_post_float_artefact_only_on_posts() -> None:
    spec = block_spec(seed=0, rows=1, length_m=20.0, canopy=CanopySpec(bottom_m=(1.2, 1.2), top_m=(2.0, 2.0)))
    w = World.from_spec(spec)
    pose = Pose2D(10.0, 0.8, 0.0)  # a post at x = 10 m, below the canopy
    clean = DepthCamera(CameraConfig(dropout=0.0, far_dropout=0.0)).render(w, pose, np.random.default_rng(4))
    cam = DepthCamera(CameraConfig(dropout=0.0, far_dropout=0.0, post_float=0.5))
    floaty = cam.render(w, pose, np.random.default_rng(4))
    post = cam.last_classes == 2
    assert post.sum() > 100
    diff = np.abs(floaty[..., 2] - clean[..., 2]) > 0.01
    assert diff[post].mean() == pytest.approx(0.5, abs=0.08)
    assert not diff[~post & np.isfinite(clean[..., 2])].any()
    assert np.all(floaty[..., 2][post & diff] < clean[..., 2][post & diff])  # floats in front


def test_crop_band_renders_the_same_points_inside_the_crop() -> None:
    w = World.from_spec(block_spec(seed=2))
    pose = w.start_pose(along_m=4.0)
    full = DepthCamera().render(w, pose, np.random.default_rng(5))
    hint = CropHint(z_m=(0.25, 1.0), y_m=(-0.1, 0.05))
    cam = DepthCamera(crop=hint)
    band = cam.render(w, pose, np.random.default_rng(5))
    v0, v1 = cam.rows
    assert 0 < v0 < v1 < 480
    inside = (full[..., 2] > 0.25) & (full[..., 2] < 1.0) & (full[..., 1] > -0.1) & (full[..., 1] < 0.05)
    assert inside.sum() > 1000
    assert np.array_equal(full[inside], band[inside])
    assert np.all(np.isnan(band[:v0]))
    assert np.all(np.isnan(band[v1:]))
    assert np.all(np.isnan(band[..., 2]) | (band[..., 2] <= 1.0))
    # and the full-frame switch ignores the hint
    assert np.array_equal(cam.render(w, pose, np.random.default_rng(5), full=True), full, equal_nan=True)


def test_same_seed_same_frame() -> None:
    w = World.from_spec(block_spec(seed=2))
    pose = w.start_pose(along_m=4.0)
    cam = DepthCamera()
    a = cam.render(w, pose, np.random.default_rng(9)).copy()
    b = cam.render(w, pose, np.random.default_rng(9))
    assert np.array_equal(a, b, equal_nan=True)


def test_tilted_mount_still_sees_the_wall() -> None:
    # camera pitched 15 degrees down: rays of a column no longer share their horizontal direction
    from scipy.spatial.transform import Rotation

    base = Rotation.from_quat(CameraMount().quaternion_xyzw)
    tilt = Rotation.from_euler("x", 15, degrees=True)  # about the camera x axis: looks down
    q = (base * tilt).as_quat()
    mount = CameraMount(quaternion_xyzw=tuple(float(v) for v in q))
    cam = DepthCamera(mount=mount)
    assert not cam.level
    cloud = cam.render(_flat_world(), Pose2D(10.0, 0.8, 0.0))
    plane = _fit(cloud[np.isfinite(cloud[..., 2]) & (cloud[..., 2] < 0.6)].reshape(-1, 1, 3))
    wall = wall_from_plane(plane, Transform.from_mount(mount), 0.0)
    assert wall.distance_m == pytest.approx(0.6, abs=2e-3)


@pytest.mark.parametrize(
    "kwargs",
    [{"width_px": 1}, {"rate_hz": 0.0}, {"hfov_deg": 200.0}, {"min_range_m": 5.0, "max_range_m": 1.0},
     {"dropout": 1.5}, {"subpixel_px": -1.0}],
)
def test_bad_camera_config(kwargs: dict[str, float]) -> None:
    with pytest.raises(ConfigError):
        CameraConfig(**kwargs)  # type: ignore[arg-type]


def test_long_face_segments_are_not_culled() -> None:
    # stations 5 m apart: the face segment in front of the camera has both ends far away
    spec = block_spec(seed=0, rows=1, length_m=20.0, canopy=CanopySpec(thickness_m=(0.4, 0.4), bottom_m=(0.3, 0.3),
                                                                       top_m=(2.5, 2.5), porosity=0.0, relief_m=0.0,
                                                                       station_m=5.0))
    w = World.from_spec(type(spec)(**{**spec.__dict__, "posts": NO_POSTS}))
    cloud = DepthCamera(crop=CropHint()).render(w, Pose2D(12.5, 0.8, 0.0))
    assert np.allclose(cloud[200:280, 300:340, 2], 0.31, atol=1e-4)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(x=st.floats(3.0, 17.0), y=st.floats(0.75, 1.75), yaw_deg=st.floats(-40.0, 40.0), back=st.booleans())
def test_every_point_lies_on_a_surface(x: float, y: float, yaw_deg: float, back: bool) -> None:
    """Noise-free points, taken back to the world frame, lie on a canopy face, the ground or nothing else."""
    from scipy.spatial.transform import Rotation

    two_rows = block_spec(seed=0, rows=2, length_m=20.0, canopy=FLAT)
    w = World.from_spec(type(two_rows)(**{**two_rows.__dict__, "posts": NO_POSTS}))
    cam = DepthCamera(CameraConfig(width_px=160, height_px=120))
    yaw = math.radians(yaw_deg) + (math.pi if back else 0.0)
    pose = Pose2D(x, y, yaw)
    cloud = cam.render(w, pose)
    p = cloud.reshape(-1, 3).astype(np.float64)
    p = p[np.isfinite(p[:, 2])]
    assert len(p) > 0
    base = Transform.from_mount(CameraMount()).apply(p)
    world_pts = Rotation.from_euler("z", yaw).apply(base) + np.array([x, y, 0.0])
    on_face0 = np.abs(world_pts[:, 1] - 0.2) < 1e-3  # row 0's left face
    on_face1 = np.abs(world_pts[:, 1] - 2.3) < 1e-3  # row 1's right face
    on_ground = np.abs(world_pts[:, 2]) < 1e-3
    on_canopy = (on_face0 | on_face1) & (world_pts[:, 2] > 0.3 - 1e-3) & (world_pts[:, 2] < 2.5 + 1e-3)
    assert np.all(on_canopy | on_ground)
    assert np.all(p[:, 2] >= cam.config.min_range_m)
