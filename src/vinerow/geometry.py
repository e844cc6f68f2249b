"""Rigid transforms between named frames, and the plane-to-robot conversion.

Rotations are scipy ``Rotation`` objects; quaternions are in ROS order
(x, y, z, w).  A transform named ``a_to_b`` maps coordinates expressed in
frame ``a`` to frame ``b``: ``p_b = a_to_b.apply(p_a)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from vinerow.config import CameraMount
from vinerow.errors import InputError
from vinerow.records import FloatArray, Plane, Pose2D, WallMeasurement


def _as_vector3(value: ArrayLike, name: str) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be three finite numbers, got shape {arr.shape}")
    return arr


@dataclass(frozen=True)
class Transform:
    """A rigid transform ``p_to = rotation.apply(p_from) + translation``."""

    rotation: Rotation
    translation: FloatArray

    @classmethod
    def from_translation_quaternion(cls, translation: ArrayLike, quaternion_xyzw: ArrayLike) -> Transform:
        """From a tf-style translation (m) and unit quaternion (x, y, z, w)."""
        t = _as_vector3(translation, "translation")
        q = np.asarray(quaternion_xyzw, dtype=np.float64)
        if q.shape != (4,) or not np.all(np.isfinite(q)):
            raise InputError(f"quaternion must be four finite numbers (x, y, z, w), got shape {q.shape}")
        norm = float(np.linalg.norm(q))
        if abs(norm - 1.0) > 1e-3:
            raise InputError(f"quaternion must have unit norm, got {norm:.6f}")
        return cls(Rotation.from_quat(q / norm), t)

    @classmethod
    def from_mount(cls, mount: CameraMount) -> Transform:
        """The camera-to-base transform of a :class:`~vinerow.config.CameraMount`."""
        return cls.from_translation_quaternion(mount.translation_m, mount.quaternion_xyzw)

    @classmethod
    def identity(cls) -> Transform:
        return cls(Rotation.identity(), np.zeros(3))

    @property
    def matrix(self) -> FloatArray:
        """The 4x4 homogeneous matrix."""
        m = np.eye(4)
        m[:3, :3] = self.rotation.as_matrix()
        m[:3, 3] = self.translation
        return m

    def apply(self, points: ArrayLike) -> FloatArray:
        """Transform points, shape (3,) or (N, 3)."""
        p = np.asarray(points, dtype=np.float64)
        if p.shape[-1:] != (3,) or p.ndim > 2:
            raise InputError(f"points must have shape (3,) or (N, 3), got {p.shape}")
        return np.asarray(self.rotation.apply(p) + self.translation, dtype=np.float64)

    def apply_vector(self, vectors: ArrayLike) -> FloatArray:
        """Rotate free vectors (normals, velocities), shape (3,) or (N, 3): no translation."""
        v = np.asarray(vectors, dtype=np.float64)
        if v.shape[-1:] != (3,) or v.ndim > 2:
            raise InputError(f"vectors must have shape (3,) or (N, 3), got {v.shape}")
        return np.asarray(self.rotation.apply(v), dtype=np.float64)

    def inverse(self) -> Transform:
        inv = self.rotation.inv()
        return Transform(inv, -inv.apply(self.translation))

    def compose(self, first: Transform) -> Transform:
        """``self ∘ first``: apply ``first`` then ``self``."""
        return Transform(self.rotation * first.rotation, self.rotation.apply(first.translation) + self.translation)


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def pose_step(prev: Pose2D, now: Pose2D) -> tuple[float, float]:
    """Distance driven (m) and yaw change (rad, wrapped to [-pi, pi]) from one planar pose to the next."""
    return (math.hypot(now.x_m - prev.x_m, now.y_m - prev.y_m),
            math.remainder(now.yaw_rad - prev.yaw_rad, math.tau))


def pose_delta(prev: Pose2D, now: Pose2D) -> tuple[float, float, float]:
    """The move from one planar pose to the next in the robot's own frame: ``(forward_m, left_m, dyaw_rad)``.

    The displacement is expressed in the frame turned by half the yaw change
    (the mid-point rule, exact for a constant-curvature arc's chord):
    ``forward = cos(yaw_m) dx + sin(yaw_m) dy``, ``left = -sin(yaw_m) dx + cos(yaw_m) dy`` with
    ``yaw_m = yaw_prev + dyaw / 2``.  ``left`` is not zero for a robot that
    crabs or whose base_link is not on the rear axle of a front-steered
    chassis (the 4WS robot in 2wd mode slides its centre sideways into every
    turn); :func:`pose_step` drops it.
    """
    dyaw = math.remainder(now.yaw_rad - prev.yaw_rad, math.tau)
    yaw_m = prev.yaw_rad + 0.5 * dyaw
    dx, dy = now.x_m - prev.x_m, now.y_m - prev.y_m
    c, s = math.cos(yaw_m), math.sin(yaw_m)
    return c * dx + s * dy, -s * dx + c * dy, dyaw


def lateral_step(forward_m: float, left_m: float, psi_mid_rad: float) -> float:
    """How far a body-frame move ``(forward, left)`` takes the robot away from a straight line to its right.

    ``psi_mid`` is the robot's yaw relative to the line (positive: turned to the left, away from a line on
    the right) over the move: ``forward · sin(psi) + left · cos(psi)``.  For a line on the left the change
    of distance is the negative of this.
    """
    return forward_m * math.sin(psi_mid_rad) + left_m * math.cos(psi_mid_rad)


def transform_plane(plane_normal: ArrayLike, plane_offset: float, a_to_b: Transform) -> tuple[FloatArray, float]:
    """Express the plane ``n . p_a + d = 0`` in frame b: returns ``(n_b, d_b)``.

    With ``p_b = R p_a + t``: ``n_b = R n`` and ``d_b = d - n_b . t``.
    """
    n = _as_vector3(plane_normal, "plane normal")
    n_b = a_to_b.apply_vector(n)
    return n_b, float(plane_offset - n_b @ a_to_b.translation)


_MIN_HORIZONTAL_NORMAL = math.sin(math.radians(5.0))  # below: a (nearly) horizontal plane, no horizontal distance


def wall_from_plane(plane: Plane, camera_to_base: Transform, stamp_s: float) -> WallMeasurement:
    """Turn a plane fitted in the camera optical frame into the robot's view of the wall.

    Follows Appendix B.4: the plane point closest to the camera,
    ``p_cam = d * n_away``, is transformed to base_link and the normal is
    rotated with the mount quaternion; ``nx`` is the normal's base_link x
    component and ``thesis_distance_m = |p_base|``.  vinerow's
    ``distance_m`` instead (the thesis value also counts the mount offset) is
    the *horizontal* distance from base_link's vertical axis to the plane,
    taken at the camera's height: ``|n·(q − p)| / |n_h|`` with
    ``q = (0, 0, z_camera)``, ``p`` a plane point and ``n_h`` the horizontal
    part of the base_link normal.  For a vertical wall this is the
    perpendicular distance from base_link's origin.  For a fitted plane that
    is tilted by noise it is not: a canopy is not a plane, the fit's tilt
    wobbles by about ±1.2 deg frame to frame (simulated D435), and the
    perpendicular distance from the origin multiplies that tilt by the
    camera's 0.7 m height (2.7 cm RMS distance error in the simulator, 0.4 cm
    at the camera's height, where the fit pivots: docs/perception.md).  A
    plane within 5 deg of horizontal (no horizontal normal to speak of) keeps
    the perpendicular distance.
    """
    n_toward = _as_vector3(plane.normal, "plane normal")
    norm = float(np.linalg.norm(n_toward))
    if not math.isfinite(plane.offset_m) or norm < 0.5:
        raise InputError("plane must have a unit normal and a finite offset")
    n_away_cam = -n_toward / norm  # PCL-style orientation: away from the camera, as the thesis uses it
    p_cam = plane.offset_m * n_away_cam
    p_base = camera_to_base.apply(p_cam)
    n_away_base = camera_to_base.apply_vector(n_away_cam)
    _, d_base = transform_plane(n_toward / norm, plane.offset_m, camera_to_base)
    distance_m = abs(d_base)
    n_horizontal = math.hypot(float(n_away_base[0]), float(n_away_base[1]))
    if n_horizontal > _MIN_HORIZONTAL_NORMAL:
        q = np.array([0.0, 0.0, float(camera_to_base.translation[2])])
        distance_m = abs(float(n_away_base @ (q - p_base))) / n_horizontal
    heading_deg = math.degrees(math.atan2(n_away_cam[0], n_away_cam[2]))  # B.7 line 6
    return WallMeasurement(
        stamp_s=float(stamp_s),
        distance_m=distance_m,
        thesis_distance_m=float(np.linalg.norm(p_base)),
        nx=float(n_away_base[0]),
        heading_deg=heading_deg,
        normal_base=n_away_base,
        point_base=p_base,
        inliers=plane.inliers,
        rms_m=plane.rms_m,
    )

