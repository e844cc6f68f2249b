"""An analytic synthetic RealSense D435 side view of a vine wall, with known truth.

A fixture for the plane-fit tests and ``bench/plane.py`` (the full
ray-casting camera of the simulator is ``vinerow.sim.camera``).  The frame is
what the thesis node receives on ``/LatCam/depth/color/points``: an
organized 640 x 480 cloud in the camera optical frame (x right, y down,
z forward), NaN where the sensor gives no depth.

Scene, per pixel ray ``r = ((u - cx) / fx, (v - cy) / fy, 1)``:

- the vine wall: the plane ``n_away . p = distance_m`` with
  ``n_away = (sin yaw, 0, cos yaw)``, covering heights from
  ``canopy_bottom_m`` to ``canopy_top_m`` above the ground;
- leaves in front of it: blobs covering ``leaf_fraction`` of the wall, each
  2 to 12 cm proud of it (outliers of a 1 cm threshold);
- gaps in the canopy (``gap_fraction``), through which the next row, 2.5 m
  further, is seen; below the canopy, the ground ``camera_height_m`` below
  the camera (both outside the thesis crop box);
- depth noise ``sigma_z = noise_coeff * z**2`` (stereo: ``z^2 * subpixel /
  (f * baseline)`` = 0.08 px / (385 px * 0.05 m) ~ 0.0042 / m), applied
  along the ray;
- NaN dropouts: ``dropout_fraction`` of the pixels, half isolated, half in
  small blocks.

With the defaults, about 230,000 points remain inside the thesis crop box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vinerow.errors import ConfigError
from vinerow.records import FloatArray


@dataclass(frozen=True)
class DepthIntrinsics:
    """Pinhole intrinsics of the depth stream (D435 at 640 x 480: fx = fy ~ 385 px)."""

    width: int = 640
    height: int = 480
    fx: float = 385.0
    fy: float = 385.0
    cx: float = 319.5
    cy: float = 239.5


@dataclass(frozen=True)
class SyntheticFrame:
    """A synthetic frame and its truth: the wall plane ``normal . p + offset_m = 0`` (normal towards the camera)."""

    points: NDArray[np.float32]  # (H, W, 3), camera optical frame, NaN = no depth
    normal: FloatArray  # (3,) unit, towards the camera
    offset_m: float  # perpendicular distance camera -> wall
    wall_mask: NDArray[np.bool_]  # (H, W) pixels that see the wall itself (not leaves, gaps, ground, NaN)


def _blobs(rng: np.random.Generator, shape: tuple[int, int], fraction: float, cell: int) -> NDArray[np.bool_]:
    """Random blobs covering about ``fraction`` of the image: a coarse random field, upsampled, thresholded."""
    h, w = shape
    gh, gw = h // cell + 2, w // cell + 2
    coarse = rng.random((gh, gw))
    # bilinear upsampling of the coarse field, with a random sub-cell offset
    oy, ox = rng.random(2) * cell
    yy = (np.arange(h) + oy) / cell
    xx = (np.arange(w) + ox) / cell
    y0 = np.minimum(yy.astype(int), gh - 2)
    x0 = np.minimum(xx.astype(int), gw - 2)
    fy = (yy - y0)[:, None]
    fx = (xx - x0)[None, :]
    field = (
        coarse[y0][:, x0] * (1 - fy) * (1 - fx)
        + coarse[y0 + 1][:, x0] * fy * (1 - fx)
        + coarse[y0][:, x0 + 1] * (1 - fy) * fx
        + coarse[y0 + 1][:, x0 + 1] * fy * fx
    )
    if fraction <= 0:
        return np.zeros(shape, dtype=bool)
    level = np.quantile(field, 1.0 - fraction)
    mask: NDArray[np.bool_] = field > level
    return mask


def synthetic_wall_frame(
    rng: np.random.Generator,
    distance_m: float = 0.6,
    yaw_deg: float = 0.0,
    *,
    camera_height_m: float = 0.7,  # config.CameraMount default: camera 0.7 m above base_link (ground)
    canopy_bottom_m: float = 0.45,
    canopy_top_m: float = 1.9,
    leaf_fraction: float = 0.2,
    gap_fraction: float = 0.05,
    dropout_fraction: float = 0.05,
    noise_coeff: float = 0.0042,
    row_spacing_m: float = 2.5,
    intrinsics: DepthIntrinsics = DepthIntrinsics(),
) -> SyntheticFrame:
    """A synthetic organized D435 frame of a wall ``distance_m`` away, yawed by ``yaw_deg`` about the camera y axis.

    Positive yaw turns the wall's normal towards +x.  Deterministic for a
    given ``rng`` state.
    """
    _check_scene(distance_m, yaw_deg, leaf_fraction, gap_fraction, dropout_fraction, canopy_bottom_m, canopy_top_m)
    k = intrinsics
    h, w = k.height, k.width
    yaw = math.radians(yaw_deg)
    n_away = np.array([math.sin(yaw), 0.0, math.cos(yaw)])

    u = np.arange(w, dtype=np.float64)
    v = np.arange(h, dtype=np.float64)
    rx = np.broadcast_to(((u - k.cx) / k.fx)[None, :], (h, w))
    ry = np.broadcast_to(((v - k.cy) / k.fy)[:, None], (h, w))
    along = n_away[0] * rx + n_away[2]  # n_away . r  (r_z = 1)

    # wall depth (z along the optical axis) where the ray meets the wall plane
    z_wall = distance_m / along
    height_at_wall = camera_height_m - ry * z_wall  # y is down
    on_canopy = (height_at_wall > canopy_bottom_m) & (height_at_wall < canopy_top_m) & (along > 0.05)

    leaves = _blobs(rng, (h, w), leaf_fraction, cell=24) & on_canopy
    gaps = _blobs(rng, (h, w), gap_fraction, cell=16) & on_canopy & ~leaves
    wall = on_canopy & ~leaves & ~gaps

    z = np.full((h, w), np.nan)
    z[wall] = z_wall[wall]
    proud = rng.uniform(0.02, 0.12, size=(h, w))
    z_leaf = (distance_m - proud) / along
    z[leaves] = z_leaf[leaves]
    behind = (gaps | ~on_canopy) & ~leaves
    _see_behind(z, behind, ry, along, distance_m, camera_height_m, canopy_bottom_m, canopy_top_m, row_spacing_m)
    z, drop = _sensor(rng, z, noise_coeff, dropout_fraction)
    wall &= ~drop

    pts = np.empty((h, w, 3), dtype=np.float32)
    pts[..., 0] = rx * z
    pts[..., 1] = ry * z
    pts[..., 2] = z
    return SyntheticFrame(points=pts, normal=-n_away, offset_m=float(distance_m), wall_mask=wall)


def _check_scene(
    distance_m: float,
    yaw_deg: float,
    leaf_fraction: float,
    gap_fraction: float,
    dropout_fraction: float,
    canopy_bottom_m: float,
    canopy_top_m: float,
) -> None:
    if not (math.isfinite(distance_m) and distance_m > 0.05):
        raise ConfigError(f"distance_m must be a finite distance > 0.05 m, got {distance_m!r}")
    if not (math.isfinite(yaw_deg) and abs(yaw_deg) < 60.0):
        raise ConfigError(f"yaw_deg must be within (-60, 60) degrees, got {yaw_deg!r}")
    for name, value in (("leaf_fraction", leaf_fraction), ("gap_fraction", gap_fraction)):
        if not 0.0 <= value < 1.0:
            raise ConfigError(f"{name} must be in [0, 1), got {value!r}")
    if not 0.0 <= dropout_fraction < 1.0:
        raise ConfigError(f"dropout_fraction must be in [0, 1), got {dropout_fraction!r}")
    if not canopy_bottom_m < canopy_top_m:
        raise ConfigError("canopy_bottom_m must be below canopy_top_m")


def _see_behind(
    z: FloatArray,
    behind: NDArray[np.bool_],
    ry: FloatArray,
    along: FloatArray,
    distance_m: float,
    camera_height_m: float,
    canopy_bottom_m: float,
    canopy_top_m: float,
    row_spacing_m: float,
) -> None:
    """Fill ``z`` where the rays pass the canopy (``behind``): the next row, or the ground, whichever comes first."""
    z_next = (distance_m + row_spacing_m) / along
    z_ground = np.where(ry > 1e-6, camera_height_m / np.maximum(ry, 1e-6), np.inf)
    z_behind = np.minimum(z_next, z_ground)
    height_next = camera_height_m - ry * z_next
    sees_next = (z_next <= z_ground) & (height_next > canopy_bottom_m) & (height_next < canopy_top_m)
    sees_ground = z_ground < z_next
    visible_behind = behind & (sees_next | sees_ground) & (z_behind < 10.0)
    z[visible_behind] = z_behind[visible_behind]


def _sensor(
    rng: np.random.Generator, z: FloatArray, noise_coeff: float, dropout_fraction: float
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """The stereo depth noise (along the ray, growing with z^2) and the NaN dropouts (half isolated, half blocks)."""
    h, w = z.shape
    z = z + rng.standard_normal((h, w)) * noise_coeff * np.square(np.nan_to_num(z, nan=0.0))
    drop = rng.random((h, w)) < dropout_fraction / 2
    drop |= _blobs(rng, (h, w), dropout_fraction / 2, cell=6)
    z[drop] = np.nan
    return z, drop
