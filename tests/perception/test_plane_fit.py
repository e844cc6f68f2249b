"""fit_plane: known answers, the synthetic wall with truth, real frames against PCL, bad input, properties."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from vinerow.errors import ConfigError, InvalidCloud, PlaneNotFound
from vinerow.io.pcd import read_pcd
from vinerow.perception.crop import CropBox, crop_mask
from vinerow.perception.plane import MIN_SAMPLE, SAMPLE_SIZE, PlaneConfig, fit_plane, warm_up
from vinerow.sim.synthetic import synthetic_wall_frame

# PCL's plane on the real frames, recorded once (Debian pcl-tools 1.13):
#   pcl_sac_segmentation_plane ../shared/data/NAME.pcd out.pcd -thresh 0.01 -max_it 1000
# prints "plane has : N points" (whole frame, no crop).
PCL_INLIERS = {
    "table_scene_mug_stereo_textured.pcd": 123727,
    "milk_cartoon_all_small_clorox.pcd": 196597,
}


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Unsigned angle between two directions (degrees)."""
    c = abs(float(a @ b)) / (np.linalg.norm(a) * np.linalg.norm(b))
    return math.degrees(math.acos(min(1.0, c)))


def brute_force_inliers(points: np.ndarray, normal: np.ndarray, offset: float, threshold: float, box) -> int:
    """Inliers of a plane by plain numpy in float64 (independent of the kernels)."""
    rows = points.reshape(-1, 3).astype(np.float64)
    keep = crop_mask(points, box).reshape(-1)
    r = rows[keep] @ normal + offset
    return int(np.count_nonzero(np.abs(r) < threshold))


def plane_points(rng: np.random.Generator, normal: np.ndarray, offset: float, n: int, extent: float = 1.0):
    """``n`` points exactly on ``normal . p + offset = 0``, spread over a square of side ``2 * extent``."""
    normal = normal / np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(normal, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    uv = rng.uniform(-extent, extent, size=(n, 2))
    return -offset * normal + uv[:, :1] * e1 + uv[:, 1:] * e2


@pytest.fixture(scope="module", autouse=True)
def _compiled() -> None:
    warm_up(np.float32)
    warm_up(np.float64)


# --- the synthetic vine wall --------------------------------------------------------------------------


@pytest.mark.parametrize(("distance", "yaw"), [(0.6, 0.0), (0.6, 12.0), (0.5, -20.0), (0.8, 5.0)])
def test_synthetic_wall_accuracy(distance: float, yaw: float) -> None:
    errors_deg, errors_mm = [], []
    for seed in range(3):
        frame = synthetic_wall_frame(np.random.default_rng(seed), distance_m=distance, yaw_deg=yaw)
        plane = fit_plane(frame.points, PlaneConfig(), np.random.default_rng(seed))
        errors_deg.append(angle_deg(plane.normal, frame.normal))
        errors_mm.append(abs(plane.offset_m - frame.offset_m) * 1e3)
        assert plane.normal @ frame.normal > 0  # both towards the camera
        # the wall pixels are the inliers (leaves are 2-12 cm proud, noise sigma ~ 1.5 mm at 0.6 m)
        assert plane.inliers >= 0.99 * frame.wall_mask.sum()
    assert np.median(errors_deg) <= 0.1
    assert np.median(errors_mm) <= 2.0


def test_synthetic_frame_has_the_thesis_point_count() -> None:
    frame = synthetic_wall_frame(np.random.default_rng(1))
    assert frame.points.shape == (480, 640, 3)
    assert frame.points.dtype == np.float32
    finite = np.isfinite(frame.points).all(axis=-1).mean()
    assert 0.9 < finite < 0.96  # about 5 % NaN dropouts
    inside = int(crop_mask(frame.points, CropBox()).sum())
    assert 215_000 < inside < 245_000  # "after the thesis crop about 230,000 points remain"
    plane = fit_plane(frame.points)
    assert plane.points == inside


def test_synthetic_without_crop_same_plane() -> None:
    frame = synthetic_wall_frame(np.random.default_rng(2), yaw_deg=8.0)
    a = fit_plane(frame.points, PlaneConfig())
    b = fit_plane(frame.points, PlaneConfig(crop=None))
    assert b.points > a.points
    assert angle_deg(a.normal, b.normal) < 0.05
    assert abs(a.offset_m - b.offset_m) < 1e-3


# --- real frames (../shared/data) ---------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(PCL_INLIERS))
def test_real_frame_at_least_pcl_inliers(shared_data: Path, name: str) -> None:
    points = read_pcd(shared_data / name)
    finite = int(np.isfinite(points).all(axis=-1).sum())
    for seed in range(3):
        plane = fit_plane(points, PlaneConfig(crop=None), np.random.default_rng(seed))
        assert plane.points == finite
        assert plane.inliers >= PCL_INLIERS[name]
        # the reported count is the plane's true count (float32 kernel vs float64 numpy: boundary points only)
        ref = brute_force_inliers(points, plane.normal, plane.offset_m, 0.01, None)
        assert abs(ref - plane.inliers) <= 10
        assert ref >= PCL_INLIERS[name]


def test_real_frame_with_crop_counts(shared_data: Path) -> None:
    points = read_pcd(shared_data / "table_scene_mug_stereo_textured.pcd")
    box = CropBox()
    plane = fit_plane(points, PlaneConfig(crop=box))
    assert plane.points == int(crop_mask(points, box).sum())
    ref = brute_force_inliers(points, plane.normal, plane.offset_m, 0.01, box)
    assert abs(ref - plane.inliers) <= 10
    # the table holds most of the cropped points
    assert plane.inliers > 0.8 * plane.points
    assert 0 < plane.rms_m < 0.01 / math.sqrt(3) + 1e-4  # uniform in the band at worst


def test_sac_plane_test_cloud(shared_data: Path) -> None:
    """PCL's own plane-segmentation test cloud (3283 points, unorganized, ascii)."""
    points = read_pcd(shared_data / "sac_plane_test.pcd")
    plane = fit_plane(points, PlaneConfig(crop=None))
    assert plane.points == 3283
    assert plane.inliers >= 2334  # pcl_sac_segmentation_plane ... -thresh 0.01 -max_it 1000: 2334
    ref = brute_force_inliers(points, plane.normal, plane.offset_m, 0.01, None)
    assert abs(ref - plane.inliers) <= 2


# --- known answers ------------------------------------------------------------------------------------


def test_exact_plane_z_equals_one() -> None:
    rng = np.random.default_rng(0)
    xy = rng.uniform(-1, 1, size=(500, 2))
    pts = np.column_stack([xy, np.ones(500)]).astype(np.float32)
    plane = fit_plane(pts, PlaneConfig(crop=None))
    np.testing.assert_allclose(plane.normal, [0, 0, -1], atol=1e-6)
    assert plane.offset_m == pytest.approx(1.0, abs=1e-6)
    assert plane.inliers == plane.points == 500
    assert plane.rms_m < 1e-6


def test_organized_and_flat_give_the_same_plane() -> None:
    frame = synthetic_wall_frame(np.random.default_rng(3))
    a = fit_plane(frame.points, rng=np.random.default_rng(5))
    b = fit_plane(frame.points.reshape(-1, 3), rng=np.random.default_rng(5))
    c = fit_plane(frame.points.astype(np.float64), rng=np.random.default_rng(5))
    np.testing.assert_array_equal(a.normal, b.normal)
    assert a.inliers == b.inliers
    assert angle_deg(a.normal, c.normal) < 1e-3
    assert abs(a.inliers - c.inliers) <= 10


def test_deterministic_for_a_seed_and_input_untouched() -> None:
    frame = synthetic_wall_frame(np.random.default_rng(4))
    before = frame.points.copy()
    a = fit_plane(frame.points, rng=np.random.default_rng(9))
    b = fit_plane(frame.points, rng=np.random.default_rng(9))
    np.testing.assert_array_equal(a.normal, b.normal)
    assert (a.offset_m, a.inliers, a.points, a.rms_m) == (b.offset_m, b.inliers, b.points, b.rms_m)
    np.testing.assert_array_equal(frame.points, before)
    assert fit_plane(frame.points).inliers == fit_plane(frame.points).inliers  # default rng is seeded


def test_non_contiguous_input() -> None:
    frame = synthetic_wall_frame(np.random.default_rng(5))
    view = frame.points[::2, ::2]  # strided view
    plane = fit_plane(view)
    assert plane.points == int(crop_mask(np.ascontiguousarray(view), CropBox()).sum())


def test_refine_false_returns_the_ransac_plane() -> None:
    frame = synthetic_wall_frame(np.random.default_rng(6))
    raw = fit_plane(frame.points, PlaneConfig(refine=False))
    refined = fit_plane(frame.points, PlaneConfig(refine=True))
    assert refined.inliers >= raw.inliers * 0.99
    assert angle_deg(refined.normal, frame.normal) <= angle_deg(raw.normal, frame.normal) + 0.05


def test_sparse_crop_uses_exact_count() -> None:
    """A crop box that keeps a small part of the frame: the sample is redrawn among the kept points."""
    frame = synthetic_wall_frame(np.random.default_rng(7))
    box = CropBox(z_m=(0.1, 1.0), y_m=(-0.1, 0.0), x_m=(-0.1, 0.1))
    plane = fit_plane(frame.points, PlaneConfig(crop=box))
    assert plane.points == int(crop_mask(frame.points, box).sum())
    assert plane.points < MIN_SAMPLE * (480 * 640 // SAMPLE_SIZE)  # the strided sample would be too small
    assert angle_deg(plane.normal, frame.normal) < 1.0


def test_points_with_inf_are_skipped() -> None:
    pts = plane_points(np.random.default_rng(1), np.array([0.0, 0.0, 1.0]), -2.0, 300).astype(np.float32)
    pts[:10, 0] = np.inf
    pts[10:20, 2] = -np.inf
    pts[20:30] = np.nan
    plane = fit_plane(pts, PlaneConfig(crop=None))
    assert plane.points == 270
    assert plane.inliers == 270


# --- the MATLAB variant (B.2): normal constrained to a reference vector ---------------------------------


def _two_planes(rng: np.random.Generator) -> np.ndarray:
    wall = plane_points(rng, np.array([0.0, 0.0, -1.0]), 0.8, 600, extent=0.3)  # z = 0.8, normal ~ z
    floor = plane_points(rng, np.array([0.0, -1.0, 0.0]), 0.5, 1400, extent=0.6)  # y = 0.5
    floor[:, 2] += 1.0
    return np.vstack([wall, floor]).astype(np.float32)


def test_reference_vector_selects_the_constrained_plane() -> None:
    pts = _two_planes(np.random.default_rng(3))
    free = fit_plane(pts, PlaneConfig(crop=None))
    assert angle_deg(free.normal, np.array([0.0, 1.0, 0.0])) < 0.1  # the bigger floor
    cons = fit_plane(pts, PlaneConfig(crop=None, reference_normal=(0.0, 0.0, 1.0), max_angle_deg=5.0))
    assert angle_deg(cons.normal, np.array([0.0, 0.0, 1.0])) < 0.1
    assert cons.offset_m == pytest.approx(0.8, abs=1e-4)
    assert cons.inliers >= 600


def test_reference_vector_without_matching_plane() -> None:
    rng = np.random.default_rng(4)
    floor = plane_points(rng, np.array([0.0, -1.0, 0.0]), 0.5, 500).astype(np.float32)
    with pytest.raises(PlaneNotFound, match=r"within 5\.0 deg"):
        fit_plane(floor, PlaneConfig(crop=None, reference_normal=(0.0, 0.0, 1.0), max_angle_deg=5.0))


def test_matlab_b2_preset() -> None:
    cfg = PlaneConfig.matlab_b2()
    assert cfg.threshold_m == 0.10
    assert cfg.reference_normal == (0.0, 0.0, 1.0)
    assert cfg.max_angle_deg == 5.0
    assert cfg.crop is None
    frame = synthetic_wall_frame(np.random.default_rng(8), yaw_deg=3.0)
    plane = fit_plane(frame.points, cfg)
    assert angle_deg(plane.normal, frame.normal) < 1.0


# --- bad input ----------------------------------------------------------------------------------------


def test_all_nan_cloud() -> None:
    with pytest.raises(InvalidCloud, match="no finite points"):
        fit_plane(np.full((480, 640, 3), np.nan, dtype=np.float32))


def test_empty_cloud() -> None:
    with pytest.raises(InvalidCloud, match="no finite points"):
        fit_plane(np.empty((0, 3), dtype=np.float32))


@pytest.mark.parametrize("n_finite", [1, 2])
def test_fewer_than_three_finite_points(n_finite: int) -> None:
    pts = np.full((100, 3), np.nan, dtype=np.float32)
    pts[:n_finite] = [[0.0, 0.0, 0.5], [0.1, 0.0, 0.5]][:n_finite]
    with pytest.raises(InvalidCloud, match=f"only {n_finite} finite points"):
        fit_plane(pts)


def test_identical_points() -> None:
    pts = np.tile(np.array([[0.1, 0.0, 0.5]], dtype=np.float32), (1000, 1))
    with pytest.raises(PlaneNotFound, match="collinear or coincident"):
        fit_plane(pts)


@pytest.mark.parametrize("refine", [True, False])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("n", [3, 50, 20_000])
def test_collinear_points(dtype: type, n: int, refine: bool) -> None:
    t = np.linspace(0.0, 1.0, n)
    pts = np.column_stack([0.3 * t - 0.1, -0.2 * t, 0.3 + 0.5 * t]).astype(dtype)
    with pytest.raises(PlaneNotFound, match="collinear or coincident"):
        fit_plane(pts, PlaneConfig(refine=refine))


def test_crop_box_that_leaves_nothing() -> None:
    frame = synthetic_wall_frame(np.random.default_rng(0))
    with pytest.raises(InvalidCloud, match=r"crop box .* leaves 0 of"):
        fit_plane(frame.points, PlaneConfig(crop=CropBox(z_m=(5.0, 6.0))))


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        (np.zeros((10, 2), np.float32), "shape"),
        (np.zeros((4, 4, 4), np.float32), "shape"),
        (np.zeros(30, np.float32), "shape"),
        (np.zeros((10, 3), np.int32), "dtype"),
        (np.zeros((10, 3), np.float16), "dtype"),
        ([[0.0, 0.0, 1.0]] * 10, "numpy array"),
    ],
)
def test_bad_array(bad: object, match: str) -> None:
    with pytest.raises(InvalidCloud, match=match):
        fit_plane(bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "kwargs",
    [
        {"threshold_m": 0.0},
        {"threshold_m": -0.01},
        {"threshold_m": math.nan},
        {"threshold_m": math.inf},
        {"confidence": 1.0},
        {"confidence": 0.0},
        {"max_iterations": 0},
        {"max_iterations": 2.5},
        {"max_iterations": True},
        {"reference_normal": (0.0, 0.0, 1.0)},
        {"max_angle_deg": 5.0},
        {"reference_normal": (0.0, 0.0, 0.0), "max_angle_deg": 5.0},
        {"reference_normal": (0.0, 0.0, 1.0), "max_angle_deg": 0.0},
        {"reference_normal": (0.0, 0.0, 1.0), "max_angle_deg": 95.0},
        {"crop": (0.1, 1.0)},
    ],
)
def test_bad_config(kwargs: dict) -> None:
    with pytest.raises(ConfigError):
        PlaneConfig(**kwargs)


def test_config_must_be_a_plane_config() -> None:
    with pytest.raises(ConfigError):
        fit_plane(np.zeros((10, 3), np.float32), config={"threshold_m": 0.01})  # type: ignore[arg-type]


# --- properties ---------------------------------------------------------------------------------------

unit_vectors = st.tuples(
    st.floats(-1, 1, allow_nan=False), st.floats(-1, 1, allow_nan=False), st.floats(-1, 1, allow_nan=False)
).filter(lambda v: math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2) > 0.1)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    normal=unit_vectors,
    offset=st.floats(0.05, 5.0),
    n=st.integers(3, 3000),
    seed=st.integers(0, 2**32 - 1),
    dtype=st.sampled_from([np.float32, np.float64]),
)
def test_exact_plane_is_recovered(normal, offset, n, seed, dtype) -> None:
    rng = np.random.default_rng(seed)
    nrm = np.array(normal) / np.linalg.norm(normal)
    pts = plane_points(rng, nrm, offset, n).astype(dtype)
    plane = fit_plane(pts, PlaneConfig(crop=None), rng)
    assert abs(np.linalg.norm(plane.normal) - 1.0) < 1e-12
    assert angle_deg(plane.normal, nrm) < 1e-3
    assert plane.offset_m == pytest.approx(offset, abs=2e-5 * max(1.0, offset))
    assert plane.inliers == n


def _noisy_scene(rng: np.random.Generator) -> np.ndarray:
    wall = plane_points(rng, np.array([0.2, 0.1, -1.0]), 0.7, 2500, extent=0.4)
    wall += rng.normal(0.0, 0.002, size=wall.shape) * np.array([0.2, 0.1, -1.0]) / np.linalg.norm([0.2, 0.1, -1.0])
    clutter = rng.uniform(-0.5, 0.5, size=(800, 3)) + np.array([0.0, 0.0, 0.6])
    return np.vstack([wall, clutter])


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    rotvec=st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-3, 3)),
    shift=st.tuples(st.floats(-2, 2), st.floats(-2, 2), st.floats(-2, 2)),
    seed=st.integers(0, 1000),
)
def test_rigid_transform_invariance(rotvec, shift, seed) -> None:
    pts = _noisy_scene(np.random.default_rng(seed))
    rot = Rotation.from_rotvec(rotvec)
    moved = rot.apply(pts) + np.array(shift)
    a = fit_plane(pts, PlaneConfig(crop=None), np.random.default_rng(1))
    b = fit_plane(moved, PlaneConfig(crop=None), np.random.default_rng(1))
    # the plane a, carried by the transform: n' = R n, d' = d - n' . t (up to the sign of the pair)
    n_moved = rot.apply(a.normal)
    d_moved = a.offset_m - float(n_moved @ np.array(shift))
    sign = 1.0 if n_moved @ b.normal > 0 else -1.0
    assert angle_deg(n_moved, b.normal) < 0.5
    assert abs(sign * d_moved - b.offset_m) < 3e-3
    assert abs(a.inliers - b.inliers) <= 0.02 * a.inliers


@settings(max_examples=50, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 2000), spread=st.floats(0.01, 10.0))
def test_normal_is_unit_and_towards_the_origin(seed, n, spread) -> None:
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(n, 3)) * spread + rng.uniform(-5, 5, size=3)
    plane = fit_plane(pts, PlaneConfig(crop=None), rng)  # random normal points: never collinear or coincident
    assert abs(np.linalg.norm(plane.normal) - 1.0) < 1e-12
    assert plane.offset_m >= 0.0
    foot = -plane.offset_m * plane.normal  # the plane point closest to the origin
    assert float(plane.normal @ (np.zeros(3) - foot)) >= 0.0
    assert 3 <= plane.inliers <= plane.points == n


def test_no_copy_of_the_frame() -> None:
    """The crop is folded into the passes: a fit allocates far less than the frame (numpy allocations)."""
    import tracemalloc

    frame = synthetic_wall_frame(np.random.default_rng(12))
    fit_plane(frame.points)
    tracemalloc.start()
    try:
        fit_plane(frame.points)
        _current, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 0.1 * frame.points.nbytes


def test_read_only_input() -> None:
    """A read-only frame (numpy.frombuffer over message bytes) is fitted without a copy, same result."""
    warm_up(np.float32, readonly=True)
    frame = synthetic_wall_frame(np.random.default_rng(13))
    ro = np.frombuffer(frame.points.tobytes(), dtype=np.float32).reshape(frame.points.shape)
    assert not ro.flags.writeable
    a = fit_plane(ro, rng=np.random.default_rng(2))
    b = fit_plane(frame.points, rng=np.random.default_rng(2))
    np.testing.assert_array_equal(a.normal, b.normal)
    assert a.inliers == b.inliers


# --- block census (boxes that keep little of the frame) -------------------------------------------------


@pytest.mark.parametrize(
    "box",
    [
        CropBox(),  # the thesis box: keeps ~40 % of the table frame (census path)
        CropBox(z_m=(0.1, 1.0), y_m=(-0.6, 0.3), x_m=(-0.2, 0.1)),  # narrower: sparse sample + census
        CropBox(z_m=(0.5, 0.9), y_m=(0.0, 0.3)),
    ],
)
def test_census_path_equals_full_passes(shared_data: Path, box: CropBox, monkeypatch: pytest.MonkeyPatch) -> None:
    """The census path reads only the blocks holding a point inside the box: same plane, same counts."""
    import vinerow.perception.plane as plane_module

    points = read_pcd(shared_data / "table_scene_mug_stereo_textured.pcd")
    results = []
    for below in (0.0, 1.01):  # never / always take the census path
        monkeypatch.setattr(plane_module, "CENSUS_BELOW", below)
        results.append(fit_plane(points, PlaneConfig(crop=box), np.random.default_rng(7)))
    full, census = results
    np.testing.assert_array_equal(full.normal, census.normal)
    assert (full.offset_m, full.inliers, full.points) == (census.offset_m, census.inliers, census.points)
    assert census.rms_m == pytest.approx(full.rms_m, rel=1e-9)
    assert census.points == int(crop_mask(points, box).sum())
    assert abs(brute_force_inliers(points, census.normal, census.offset_m, 0.01, box) - census.inliers) <= 10


def test_census_path_on_synthetic_blocks(monkeypatch: pytest.MonkeyPatch) -> None:
    """Points inside the box only in scattered blocks, the last block partial: every inlier is found."""
    import vinerow.perception.plane as plane_module

    rng = np.random.default_rng(3)
    n = 100_003  # not a multiple of the block size
    pts = np.full((n, 3), np.nan, np.float32)
    pts[:, 2] = 5.0  # finite but outside the box (z < 1)
    on = np.zeros(n, bool)
    on[rng.choice(n, 3000, replace=False)] = True  # isolated points, spread over most blocks
    on[n - 7 :] = True  # the partial last block
    on[1280:1920] = True  # five whole blocks
    k = int(on.sum())
    plane = plane_points(rng, np.array([0.1, -0.2, 1.0]), -0.5, k, extent=0.2)
    pts[on] = plane.astype(np.float32)
    pts[~on, 0] = 0.0
    pts[~on, 1] = 0.0
    box = CropBox()
    inside = int(crop_mask(pts, box).sum())
    results = []
    for below in (0.0, 1.01):
        monkeypatch.setattr(plane_module, "CENSUS_BELOW", below)
        results.append(fit_plane(pts, PlaneConfig(crop=box), np.random.default_rng(0)))
    for p in results:
        assert p.points == inside
        assert p.inliers == inside
    assert results[0].inliers == results[1].inliers
    assert angle_deg(results[1].normal, np.array([0.1, -0.2, 1.0])) < 1e-3
