"""A RealSense D435 depth camera model ray-cast against the vineyard.

``DepthCamera.render(world, pose)`` returns what the RealSense ROS driver
publishes as an organized PointCloud2: a ``(480, 640, 3)`` float32 array of
points in the camera optical frame (x right, y down, z forward), NaN where
the camera has no depth.  The camera sits on the robot at a
:class:`vinerow.config.CameraMount` (camera optical frame -> base_link);
base_link is at ground level (z = 0) at the robot's :class:`Pose2D`.

Noise model (docs/simulator.md): depth RMS error
``sigma_z = subpixel * z^2 / (f_x * baseline)`` (Intel's D400 formula, 50 mm
baseline, 0.08 px subpixel), a fill-rate loss (dropouts) that grows with
depth, and three switchable outdoor artefacts: ``sunlight`` (the IR
projector is washed out: range limited and fill rate falling with depth),
``speckle`` (isolated pixels with random depth) and ``post_float`` (stereo
mismatches at the repetitive posts: a few pixels of disparity, so depth
floats in front of the post).  Random numbers come from a per-pixel integer
hash of a seed drawn from the caller's generator each frame, normals from a
small shuffled inverse-CDF table: no transcendental function per pixel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vinerow.config import CameraMount
from vinerow.errors import ConfigError
from vinerow.geometry import Transform
from vinerow.records import FloatArray, Pose2D
from vinerow.sim import _raycast
from vinerow.sim.world import World


@dataclass(frozen=True)
class CameraConfig:
    """D435 depth stream settings; defaults from Intel's D435 datasheet and the thesis (640x480 at 30 Hz)."""

    width_px: int = 640  # thesis ch. 3.3.2: 640x480 depth at 30 fps
    height_px: int = 480
    rate_hz: float = 30.0
    hfov_deg: float = 87.0  # D435 datasheet depth FOV 87 x 58 degrees
    vfov_deg: float = 58.0
    min_range_m: float = 0.175  # datasheet min-Z at 640x480 (about 0.1 to 0.2 m by resolution)
    max_range_m: float = 10.0  # the driver's clip distance (datasheet: about 10 m)
    baseline_m: float = 0.050  # D435 stereo baseline
    subpixel_px: float = 0.08  # Intel's typical subpixel RMS for D4xx
    dropout: float = 0.01  # base fraction of pixels without depth
    far_dropout: float = 0.05  # extra dropout at max_range (grows with (z/max)^2)
    sunlight: bool = False  # outdoor sun: range and fill rate fall
    sunlight_range_m: float = 4.0
    sunlight_far_dropout: float = 0.6
    speckle: float = 0.0  # fraction of pixels with a random depth (e.g. 0.002)
    post_float: float = 0.0  # fraction of post pixels with a stereo mismatch (e.g. 0.3)

    def __post_init__(self) -> None:
        if self.width_px < 2 or self.height_px < 2:
            raise ConfigError(f"CameraConfig image size must be at least 2x2, got {self.width_px}x{self.height_px}")
        for name in ("rate_hz", "min_range_m", "max_range_m", "baseline_m", "sunlight_range_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"CameraConfig.{name} must be positive, got {v!r}")
        for name in ("hfov_deg", "vfov_deg"):
            v = getattr(self, name)
            if not 1.0 <= v <= 170.0:
                raise ConfigError(f"CameraConfig.{name} must be in [1, 170], got {v!r}")
        if self.min_range_m >= self.max_range_m:
            raise ConfigError("CameraConfig.min_range_m must be below max_range_m")
        for name in ("dropout", "far_dropout", "sunlight_far_dropout", "speckle", "post_float"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ConfigError(f"CameraConfig.{name} must be in [0, 1], got {v!r}")
        if self.subpixel_px < 0:
            raise ConfigError(f"CameraConfig.subpixel_px must be >= 0, got {self.subpixel_px!r}")

    @property
    def fx_px(self) -> float:
        return (self.width_px / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def fy_px(self) -> float:
        return (self.height_px / 2.0) / math.tan(math.radians(self.vfov_deg) / 2.0)

    @property
    def sigma_coef_per_m(self) -> float:
        """``sigma_z = sigma_coef * z^2``."""
        return self.subpixel_px / (self.fx_px * self.baseline_m)


@dataclass(frozen=True)
class CropHint:
    """What the consumer of the frames can use: a box in the camera frame (open intervals, metres).

    The renderer then skips the image rows whose rays cannot reach the box
    and stops the rays beyond ``z_m[1]`` (those pixels come out NaN), which
    changes nothing for a consumer that crops to the same box.
    """

    z_m: tuple[float, float] = (0.1, 1.0)
    y_m: tuple[float, float] = (-0.6, 0.3)


def world_segments(world: World) -> tuple[FloatArray, FloatArray]:
    """Ray-casting tables of a world: face segments with vines, and circles (posts and trunks); cached."""
    cached = getattr(world, "_raycast_tables", None)
    if cached is not None:
        return cached  # type: ignore[no-any-return]
    rows = []
    for fi, f in enumerate(world.faces):
        idx = np.nonzero(f.present)[0]
        a, b = idx, idx + 1
        seg_dir = f.xy[b] - f.xy[a]
        length = np.linalg.norm(seg_dir, axis=1)
        normal = np.column_stack([seg_dir[:, 1], -seg_dir[:, 0]]) / np.maximum(length, 1e-12)[:, None]
        # orient the segment normal like the face's outward normal
        sign = np.sign(np.sum(normal * (f.outward[a] + f.outward[b]), axis=1))
        normal *= sign[:, None]
        rows.append(np.column_stack([
            f.xy[a], f.xy[b], f.s_m[a], f.s_m[b], f.bottom_m[a], f.bottom_m[b], f.top_m[a], f.top_m[b],
            f.thickness_m[a], f.thickness_m[b], normal, np.full(len(a), float(fi)),
        ]))
    segs = np.ascontiguousarray(np.concatenate(rows) if rows else np.zeros((0, 15)))
    trunk = world.posts[:, 2] < world.spec.posts.radius_m - 1e-9
    circles = np.ascontiguousarray(np.column_stack([world.posts, trunk.astype(np.float64)]))
    world._raycast_tables = (segs, circles)  # type: ignore[attr-defined]
    return segs, circles


def cull(segs: FloatArray, circles: FloatArray, px: float, py: float, reach_m: float,
         axis_x: float, axis_y: float, half_width: float) -> tuple[FloatArray, FloatArray]:
    """Keep the segments and circles within ``reach_m`` of (px, py) and in front of the camera's image plane.

    ``axis`` is the horizontal optical axis; ``half_width`` the largest
    horizontal tangent of the field of view (rays run at most that far
    sideways per metre along the axis).  A segment is kept when its nearest
    point is within ``reach_m + 0.05``, one of its ends is in front of the
    image plane, and its ends are not both more than 0.3 m outside the same
    side of the horizontal field of view; a circle when its centre is within
    ``reach_m + radius`` and not more than a radius behind the image plane.
    One compiled loop per table (``_raycast.cull_tables``); the rows keep
    their order.
    """
    return _raycast.cull_tables(np.ascontiguousarray(segs, dtype=np.float64),
                                np.ascontiguousarray(circles, dtype=np.float64), float(px), float(py),
                                float(reach_m), float(axis_x), float(axis_y), float(half_width))


class DepthCamera:
    """The D435 on the robot: ray directions precomputed once, one :meth:`render` per frame.

    ``crop``: render only what a consumer cropping to that box can use
    (unless ``render(full=True)``).  ``parallel``: split the image rows over
    numba's threads (see docs/simulator.md for when it pays).
    """

    def __init__(self, config: CameraConfig = CameraConfig(), mount: CameraMount = CameraMount(),  # noqa: B008
                 crop: CropHint | None = None, parallel: bool = False) -> None:
        self.config = config
        self.parallel = parallel
        self.mount = mount
        self.crop = crop
        self.camera_to_base = Transform.from_mount(mount)
        w, h = config.width_px, config.height_px
        self.xn = ((np.arange(w) + 0.5 - w / 2.0) / config.fx_px).astype(np.float64)
        self.yn = ((np.arange(h) + 0.5 - h / 2.0) / config.fy_px).astype(np.float64)
        d_cam = np.stack(np.broadcast_arrays(self.xn[None, :], self.yn[:, None], np.ones((h, 1))), axis=-1)
        d_base = self.camera_to_base.apply_vector(d_cam.reshape(-1, 3)).reshape(h, w, 3)
        hlen = np.hypot(d_base[..., 0], d_base[..., 1])
        if np.any(hlen < 1e-6):
            raise ConfigError("camera mount looks straight up or down: some rays have no horizontal direction")
        self.hlen = np.ascontiguousarray(hlen)
        self.hbx = np.ascontiguousarray(d_base[..., 0] / hlen)
        self.hby = np.ascontiguousarray(d_base[..., 1] / hlen)
        self.slope = np.ascontiguousarray(d_base[..., 2] / hlen, dtype=np.float32)
        self.inv_hlen = np.ascontiguousarray(1.0 / hlen, dtype=np.float32)
        height = float(self.camera_to_base.translation[2])
        if height <= 0:
            raise ConfigError(f"camera must be above the ground (base_link z = 0), mount z = {height}")
        with np.errstate(divide="ignore"):
            ground = np.where(self.slope < 0, height / np.maximum(-self.slope.astype(np.float64), 1e-300), np.inf)
        # float32 per-pixel tables: half the memory traffic in the hot loop
        self.ground_t = np.ascontiguousarray(ground, dtype=np.float32)
        self.level = bool(np.all(np.abs(self.hbx - self.hbx[:1]) < 1e-9) and np.all(np.abs(self.hby - self.hby[:1])
                                                                                   < 1e-9))
        axis = self.camera_to_base.apply_vector(np.array([0.0, 0.0, 1.0]))
        ah = math.hypot(axis[0], axis[1])
        self._axis = (axis[0] / ah, axis[1] / ah) if ah > 1e-6 else (1.0, 0.0)
        # largest sideways tangent of any ray w.r.t. the horizontal axis
        along = self.hbx * self._axis[0] + self.hby * self._axis[1]
        side = -self.hbx * self._axis[1] + self.hby * self._axis[0]
        self._half_width = float(np.max(np.abs(side) / np.maximum(along, 1e-3)))
        self.rows = self._row_band()
        table_rng = np.random.default_rng(0x0D435)
        # standard normals at evenly spaced probabilities (inverse CDF), shuffled: exact mean 0, std ~1
        probs = (np.arange(_raycast.GAUSS_TABLE_SIZE) + 0.5) / _raycast.GAUSS_TABLE_SIZE
        from scipy.special import ndtri

        gauss = ndtri(probs)
        self._gauss = (table_rng.permutation(gauss) / gauss.std()).astype(np.float32)
        self._klass = np.zeros((h, w), dtype=np.uint8)
        self._hitbuf = np.empty((_raycast.MAX_HITS, _raycast.HIT_FIELDS, w))  # column-minor: rows sweep it in order
        self._counts = np.zeros(w, dtype=np.int64)

    @property
    def period_s(self) -> float:
        return 1.0 / self.config.rate_hz

    def _row_band(self) -> tuple[int, int]:
        """Image rows whose points can fall inside the crop hint (all rows without one)."""
        h = self.config.height_px
        if self.crop is None:
            return 0, h
        z0, z1 = self.crop.z_m
        y0, y1 = self.crop.y_m
        ok = []
        for _v, t in enumerate(self.yn):
            # y = z t for z in (z0, z1): the interval (z0 t, z1 t) must meet (y0, y1)
            lo, hi = sorted((z0 * t, z1 * t))
            ok.append(hi > y0 and lo < y1)
        idx = np.nonzero(ok)[0]
        if len(idx) == 0:
            return 0, 0
        return int(idx[0]), int(idx[-1]) + 1

    def camera_pose_world(self, pose: Pose2D) -> tuple[float, float, float]:
        t = self.camera_to_base.translation
        c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
        return pose.x_m + c * t[0] - s * t[1], pose.y_m + s * t[0] + c * t[1], float(t[2])

    def render(self, world: World, pose: Pose2D, rng: np.random.Generator | None = None,
               full: bool = False, out: NDArray[np.float32] | None = None) -> NDArray[np.float32]:
        """One organized cloud ``(H, W, 3)`` float32 in the camera optical frame, NaN where no depth.

        ``full=True`` renders every pixel to the camera's range even with a
        crop hint (for recording and ROS).  ``rng`` draws the frame's noise
        seed (None: noise-free, no dropouts).
        """
        cfg = self.config
        h, w = cfg.height_px, cfg.width_px
        if out is None:
            out = np.empty((h, w, 3), dtype=np.float32)
        v0, v1 = (0, h) if (full or self.crop is None) else self.rows
        max_z = min(cfg.max_range_m, cfg.sunlight_range_m) if cfg.sunlight else cfg.max_range_m
        z_clip = max_z if (full or self.crop is None) else min(max_z, self.crop.z_m[1])
        t_max = z_clip * float(self.hlen.max()) + 1e-6
        px, py, pz = self.camera_pose_world(pose)
        c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
        ax = c * self._axis[0] - s * self._axis[1]
        ay = s * self._axis[0] + c * self._axis[1]
        segs_all, circles_all = world_segments(world)
        segs, circles = cull(segs_all, circles_all, px, py, t_max, ax, ay, self._half_width)
        if rng is None:
            seed = np.zeros(1, dtype=np.uint64)
            p_drop = far = speckle = p_float = sigma = 0.0
        else:
            # one 64-bit seed per frame; every pixel hashes it with its index (no tables to stream)
            seed = rng.integers(0, 2**63, size=1, dtype=np.uint64)
            p_drop, speckle, p_float = cfg.dropout, cfg.speckle, cfg.post_float
            far = cfg.sunlight_far_dropout if cfg.sunlight else cfg.far_dropout
            sigma = cfg.sigma_coef_per_m
        kernel = _raycast.render_cloud_parallel if (self.parallel and self.level) else _raycast.render_cloud
        kernel(out, self._klass, v0, v1, px, py, pz, c, s, self.hbx, self.hby, self.slope, self.inv_hlen,
               self.ground_t, self.xn, self.yn, self.level, t_max, z_clip, segs, circles, world.texture,
               1.0 / world.texture_cell_m, self._hitbuf, self._counts, cfg.min_range_m, max_z, rng is not None, seed,
               self._gauss, sigma, p_drop, far, speckle, p_float, cfg.fx_px * cfg.baseline_m)
        return out

    @property
    def last_classes(self) -> NDArray[np.uint8]:
        """Per-pixel class of the last render (0 none, 1 canopy, 2 post, 3 trunk, 4 ground), before noise."""
        return self._klass
