"""geometry: rigid transforms (round trips, composition) and wall_from_plane against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from vinerow.checks import check_positive
from vinerow.config import CameraMount
from vinerow.errors import ConfigError, InputError
from vinerow.geometry import (
    Transform,
    lateral_step,
    pose_delta,
    pose_step,
    transform_plane,
    wall_from_plane,
    wrap_angle,
)
from vinerow.records import Plane, Pose2D

quaternions = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4).filter(
    lambda q: math.sqrt(sum(v * v for v in q)) > 0.1
)
vectors = st.tuples(*[st.floats(-10, 10, allow_nan=False)] * 3)


def make(t, q) -> Transform:
    q = np.array(q) / np.linalg.norm(q)
    return Transform.from_translation_quaternion(t, q)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(t=vectors, q=quaternions, p=vectors)
def test_inverse_round_trip(t, q, p) -> None:
    tf = make(t, q)
    np.testing.assert_allclose(tf.inverse().apply(tf.apply(p)), p, atol=1e-9)
    np.testing.assert_allclose(tf.apply(tf.inverse().apply(p)), p, atol=1e-9)
    np.testing.assert_allclose(tf.compose(tf.inverse()).matrix, np.eye(4), atol=1e-9)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(t1=vectors, q1=quaternions, t2=vectors, q2=quaternions, p=vectors)
def test_compose_applies_first_then_self(t1, q1, t2, q2, p) -> None:
    a, b = make(t1, q1), make(t2, q2)
    np.testing.assert_allclose(b.compose(a).apply(p), b.apply(a.apply(p)), atol=1e-9)
    np.testing.assert_allclose(b.compose(a).matrix, b.matrix @ a.matrix, atol=1e-9)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(t=vectors, q=quaternions, n=vectors, d=st.floats(-5, 5), uv=st.tuples(st.floats(-3, 3), st.floats(-3, 3)))
def test_transform_plane_keeps_points_on_the_plane(t, q, n, d, uv) -> None:
    n = np.array(n)
    assume(np.linalg.norm(n) >= 0.1)  # a direction, not a point near zero
    n = n / np.linalg.norm(n)
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    p = -d * n + uv[0] * e1 + uv[1] * e2  # a point on n . p + d = 0
    tf = make(t, q)
    n_b, d_b = transform_plane(n, d, tf)
    assert abs(float(n_b @ tf.apply(p)) + d_b) < 1e-8
    assert abs(np.linalg.norm(n_b) - 1.0) < 1e-12


def test_apply_vector_ignores_translation() -> None:
    tf = Transform.from_translation_quaternion([1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(tf.apply_vector([1.0, 0.0, 0.0]), [1.0, 0.0, 0.0])
    np.testing.assert_allclose(tf.apply([1.0, 0.0, 0.0]), [2.0, 2.0, 3.0])
    np.testing.assert_allclose(tf.apply(np.zeros((4, 3))), np.tile([1.0, 2.0, 3.0], (4, 1)))


def test_default_mount_axes() -> None:
    """Right-looking camera: optical z = -y_base, x = -x_base, y = -z_base (config.CameraMount)."""
    tf = Transform.from_mount(CameraMount())
    r = tf.rotation.as_matrix()
    np.testing.assert_allclose(r @ [0, 0, 1], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(r @ [1, 0, 0], [-1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(r @ [0, 1, 0], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(tf.translation, [0.0, -0.29, 0.7])


def wall_plane(distance: float, yaw_deg: float) -> Plane:
    """A wall ``distance`` in front of the camera, its away-normal yawed by ``yaw_deg`` about the camera y axis."""
    yaw = math.radians(yaw_deg)
    n_away = np.array([math.sin(yaw), 0.0, math.cos(yaw)])
    return Plane(normal=-n_away, offset_m=distance, inliers=100, points=120, rms_m=0.001)


def test_wall_from_plane_square_on() -> None:
    """Wall 0.6 m in front of the default camera, square on.

    Hand computation: n_away_cam = (0, 0, 1), p_cam = (0, 0, 0.6);
    p_base = R p_cam + t = (0, -0.6, 0) + (0, -0.29, 0.7) = (0, -0.89, 0.7);
    |p_base| = sqrt(0.89**2 + 0.7**2); normal away in base = (0, -1, 0): nx = 0;
    base_link origin -> wall: 0.6 + 0.29 = 0.89 m; heading atan2(0, 1) = 0.
    """
    w = wall_from_plane(wall_plane(0.6, 0.0), Transform.from_mount(CameraMount()), stamp_s=12.5)
    assert w.stamp_s == 12.5
    assert w.distance_m == pytest.approx(0.89, abs=1e-12)
    assert w.thesis_distance_m == pytest.approx(math.hypot(0.89, 0.7), abs=1e-12)
    assert w.nx == pytest.approx(0.0, abs=1e-12)
    assert w.heading_deg == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(w.normal_base, [0.0, -1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(w.point_base, [0.0, -0.89, 0.7], atol=1e-12)
    assert (w.inliers, w.rms_m) == (100, 0.001)


@pytest.mark.parametrize("yaw_deg", [-20.0, -5.0, 10.0, 30.0])
def test_wall_from_plane_yawed(yaw_deg: float) -> None:
    """Yawed wall: n_away_cam = (sin a, 0, cos a) -> base (-sin a, -cos a, 0); d_base = 0.6 + 0.29 cos a."""
    a = math.radians(yaw_deg)
    w = wall_from_plane(wall_plane(0.6, yaw_deg), Transform.from_mount(CameraMount()), stamp_s=0.0)
    np.testing.assert_allclose(w.normal_base, [-math.sin(a), -math.cos(a), 0.0], atol=1e-12)
    assert w.nx == pytest.approx(-math.sin(a), abs=1e-12)
    assert w.heading_deg == pytest.approx(yaw_deg, abs=1e-9)
    assert w.distance_m == pytest.approx(0.6 + 0.29 * math.cos(a), abs=1e-12)
    p_cam = 0.6 * np.array([math.sin(a), 0.0, math.cos(a)])
    p_base = np.array([-p_cam[0], -p_cam[2] - 0.29, 0.7])
    np.testing.assert_allclose(w.point_base, p_base, atol=1e-12)
    assert w.thesis_distance_m == pytest.approx(float(np.linalg.norm(p_base)), abs=1e-12)


def test_wall_from_plane_identity_mount() -> None:
    w = wall_from_plane(wall_plane(1.5, 0.0), Transform.identity(), stamp_s=0.0)
    assert w.distance_m == pytest.approx(1.5)
    assert w.thesis_distance_m == pytest.approx(1.5)


def test_wall_from_plane_rejects_bad_plane() -> None:
    bad = Plane(normal=np.zeros(3), offset_m=0.5, inliers=0, points=0, rms_m=0.0)
    with pytest.raises(InputError):
        wall_from_plane(bad, Transform.identity(), 0.0)
    nan_offset = Plane(normal=np.array([0.0, 0.0, -1.0]), offset_m=math.nan, inliers=0, points=0, rms_m=0.0)
    with pytest.raises(InputError):
        wall_from_plane(nan_offset, Transform.identity(), 0.0)


@pytest.mark.parametrize(
    ("t", "q"),
    [
        ([0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
        ([0.0, 0.0, math.nan], [0.0, 0.0, 0.0, 1.0]),
        ([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 2.0]),
        ([0.0, 0.0, 0.0], [0.0, math.inf, 0.0, 1.0]),
    ],
)
def test_bad_transform(t, q) -> None:
    with pytest.raises(InputError):
        Transform.from_translation_quaternion(t, q)


def test_apply_rejects_bad_shapes() -> None:
    tf = Transform.identity()
    with pytest.raises(InputError):
        tf.apply(np.zeros((2, 2)))
    with pytest.raises(InputError):
        tf.apply_vector(np.zeros((2, 2, 3)))


def test_from_translation_quaternion_matches_scipy() -> None:
    q = Rotation.from_euler("xyz", [10, 20, 30], degrees=True).as_quat()
    tf = Transform.from_translation_quaternion([1, 2, 3], q)
    np.testing.assert_allclose(tf.matrix[:3, :3], Rotation.from_quat(q).as_matrix(), atol=1e-12)


@pytest.mark.parametrize(("angle", "wrapped"), [(0.0, 0.0), (math.pi, -math.pi), (3 * math.pi / 2, -math.pi / 2),
                                                (-3 * math.pi / 2, math.pi / 2), (7.0, 7.0 - 2 * math.pi)])
def test_wrap_angle(angle: float, wrapped: float) -> None:
    assert wrap_angle(angle) == pytest.approx(wrapped)


def test_check_positive() -> None:
    assert check_positive(2, "x") == 2.0
    for bad in (0.0, -1.0, math.nan, math.inf, "1"):
        with pytest.raises(ConfigError):
            check_positive(bad, "x")  # type: ignore[arg-type]


@pytest.mark.parametrize("tilt_deg", [-8.0, -2.0, 0.0, 3.0, 12.0])
def test_wall_distance_is_horizontal_at_the_camera_height(tilt_deg: float) -> None:
    """A wall through the point 0.6 m right of the camera, tilted (rolled about the row axis) by ``tilt_deg``.

    Camera at (0, -0.29, 0.7) in base_link looking along -y.  The plane holds
    q = (0, -0.89, 0.7) whatever its tilt, so the horizontal distance from
    base_link's vertical axis at the camera's height is 0.89 m; the
    perpendicular distance from the origin would be 0.89 cos t + 0.7 sin t,
    off by 0.7 m x the tilt.
    """
    t = math.radians(tilt_deg)
    n_away_base = np.array([0.0, -math.cos(t), math.sin(t)])  # away from the robot, tilted
    q = np.array([0.0, -0.89, 0.7])
    mount = Transform.from_mount(CameraMount())
    base_to_cam = mount.inverse()
    n_cam = base_to_cam.apply_vector(n_away_base)
    q_cam = base_to_cam.apply(q)
    offset = float(n_cam @ q_cam)  # n_away . p = offset on the plane; toward-normal form: -n_away . p + offset = 0
    w = wall_from_plane(Plane(normal=-n_cam, offset_m=offset, inliers=100, points=100, rms_m=0.0), mount, 0.0)
    assert w.distance_m == pytest.approx(0.89, abs=1e-9)
    perpendicular = abs(float(n_away_base @ q))
    assert perpendicular == pytest.approx(0.89 * math.cos(t) + 0.7 * math.sin(t), abs=1e-9)


def test_wall_distance_of_a_nearly_horizontal_plane_is_the_perpendicular_one() -> None:
    """The ground 0.7 m below the camera: no horizontal normal, the distance stays |d| from base_link's origin."""
    mount = Transform.from_mount(CameraMount())
    n_up_base = np.array([0.0, 0.0, 1.0])
    n_cam = mount.inverse().apply_vector(n_up_base)  # toward the camera (it is above the ground)
    w = wall_from_plane(Plane(normal=n_cam, offset_m=0.7, inliers=100, points=100, rms_m=0.0), mount, 0.0)
    assert w.distance_m == pytest.approx(0.0, abs=1e-9)  # base_link's origin lies on the ground plane


# --- planar pose differences --------------------------------------------------------------------


def test_pose_delta_known_answers() -> None:
    """Straight ahead, a pure crab to the left, and a quarter arc of radius 1 m."""
    assert pose_delta(Pose2D(1.0, 2.0, 0.0), Pose2D(1.5, 2.0, 0.0)) == pytest.approx((0.5, 0.0, 0.0))
    f, left, dyaw = pose_delta(Pose2D(0.0, 0.0, math.pi / 2), Pose2D(-0.2, 0.0, math.pi / 2))
    assert (f, left, dyaw) == pytest.approx((0.0, 0.2, 0.0), abs=1e-12)  # facing +y, moved to -x: to its left
    f, left, dyaw = pose_delta(Pose2D(0.0, 0.0, 0.0), Pose2D(1.0, 1.0, math.pi / 2))  # arc, centre (0, 1)
    assert dyaw == pytest.approx(math.pi / 2)
    assert f == pytest.approx(math.sqrt(2.0))  # the chord, along the mid-arc heading
    assert left == pytest.approx(0.0, abs=1e-12)


def test_pose_delta_wraps_the_yaw_change() -> None:
    _, _, dyaw = pose_delta(Pose2D(0.0, 0.0, math.pi - 0.01), Pose2D(0.0, 0.0, -math.pi + 0.01))
    assert dyaw == pytest.approx(0.02)


@settings(max_examples=200, deadline=None)
@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(-4, 4), st.floats(-1, 1), st.floats(-1, 1),
       st.floats(-1, 1))
def test_pose_delta_round_trip_and_agrees_with_pose_step(x, y, yaw, f, left, dyaw) -> None:
    """Rebuilding the new pose from (forward, left, dyaw) gives it back; its length is pose_step's distance."""
    prev = Pose2D(x, y, yaw)
    ym = yaw + 0.5 * dyaw
    now = Pose2D(x + f * math.cos(ym) - left * math.sin(ym), y + f * math.sin(ym) + left * math.cos(ym), yaw + dyaw)
    f2, left2, dyaw2 = pose_delta(prev, now)
    assert (f2, left2, dyaw2) == pytest.approx((f, left, dyaw), abs=1e-9)
    ds, dyaw3 = pose_step(prev, now)
    assert ds == pytest.approx(math.hypot(f2, left2), abs=1e-9)
    assert dyaw3 == pytest.approx(dyaw2, abs=1e-12)


def test_lateral_step_known_answers() -> None:
    assert lateral_step(1.0, 0.0, 0.0) == 0.0  # parallel to the line: no change
    assert lateral_step(1.0, 0.0, math.radians(30.0)) == pytest.approx(0.5)  # turned away from it
    assert lateral_step(0.0, 0.1, 0.0) == pytest.approx(0.1)  # slid to the left, away from a line on the right
    assert lateral_step(0.0, 0.1, math.pi / 2) == pytest.approx(0.0, abs=1e-12)  # square to it: along it
