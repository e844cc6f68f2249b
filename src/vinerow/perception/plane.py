"""RANSAC plane fit with a least-squares refit, the crop folded in (thesis Appendix B.3, B.2).

The thesis node (B.3) crops the cloud (:mod:`vinerow.perception.crop`) and
runs PCL's ``SACSegmentation`` (``SACMODEL_PLANE``, ``SAC_RANSAC``,
threshold 0.01 m, ``setOptimizeCoefficients(true)``).  :func:`fit_plane`
gives the same result record, at a fraction of the cost:

1. one sparse pass draws a stratified uniform random sample (about
   :data:`SAMPLE_SIZE` points) of the usable points (finite, inside the box);
2. RANSAC runs on the sample only: 3-point hypotheses, preemptive scoring,
   adaptive iteration count ``log(1 - p) / log(1 - w**3)`` capped at
   ``max_iterations``, an optional angular constraint to a reference vector
   (the MATLAB ``pcfitplane`` variant of B.2); the winner is refined by
   least squares on its sample inliers while its sample count does not drop;
3. two full passes over the cloud (crop folded in, no copy): select the
   inliers of the winner and refit by the smallest eigenvector of their
   covariance, then count the inliers of the refit; the candidate with more
   inliers is returned, with its exact full-cloud count and RMS.

When the sample says the box keeps less than half of the cloud, one light
census pass first lists the blocks of :data:`CENSUS_BLOCK` points that hold
a point inside the box, and the two passes read only those (exact).

See docs/perception.md for the measurements behind each step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from vinerow.checks import check_in_range, check_positive
from vinerow.errors import ConfigError, InvalidCloud, PlaneNotFound
from vinerow.perception import _kernels as k
from vinerow.perception.crop import NO_CROP_BOUNDS, CropBox, as_point_rows
from vinerow.records import Plane

SAMPLE_SIZE = 4096  # RANSAC sample (points); docs/perception.md: accuracy vs time
PREEMPT_BLOCK = 64  # RANSAC scores a hypothesis on the sample in blocks of this many points ...
PREEMPT_SIGMA = 2.0  # ... and drops it when its running count is this many sigmas below the best's
MIN_SAMPLE = 1024  # below this the strided sample is redrawn from an exact count of the usable points
CENSUS_BLOCK = 128  # points per block of the block census (docs/perception.md: 128 beat 256 and 512)
CENSUS_BELOW = 0.5  # block census when the sample says the box keeps less than this fraction of the cloud
_COLLINEAR_Q = 1e-10  # about lambda_mid / lambda_max of the inliers' covariance below this: a line, not a plane
_MASK62 = (1 << 62) - 1
_MASK64 = (1 << 64) - 1
# rng=None: the seed word numpy.random.default_rng(0) would give (computed once; the fit is deterministic)
_DEFAULT_WORD = int(np.random.default_rng(0).bit_generator.random_raw())
# reference normal when there is none: read, never written, by the kernels (kept writeable: a read-only array
# is another numba type, with its own compiled code)
_NO_REF = np.zeros(3)


def _seeds(word: int) -> tuple[int, int, int, int]:
    """Four kernel seeds in [1, 2**62) from one 64-bit random word (splitmix64 steps; pure integer math).

    One ``bit_generator.random_raw()`` call costs 0.2 us; ``Generator.integers(1, 2**62, size=3)`` cost 4.9 us
    per fit (measured), a visible share of the per-call overhead on small clouds.
    """
    out = []
    z = word
    for _ in range(4):
        z = (z + 0x9E3779B97F4A7C15) & _MASK64
        x = z
        x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
        x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK64
        x ^= x >> 31
        out.append((x & _MASK62) | 1)
    return out[0], out[1], out[2], out[3]


@lru_cache(maxsize=64)
def _bounds_array(bounds: tuple[float, ...], dtype: str) -> NDArray[np.floating]:
    """The six crop bounds as an array of the cloud's dtype, built once per (box, dtype).

    A private cache of tiny arrays (at most 64 of 24-48 bytes): the kernels only read them, so sharing them
    between calls and threads is safe (``lru_cache`` itself is thread-safe).  Not exposed to users.
    """
    return np.asarray(bounds, dtype=dtype)


@dataclass(frozen=True)
class PlaneConfig:
    """Settings of :func:`fit_plane`; defaults are the thesis C++ node's (Appendix B.3)."""

    threshold_m: float = 0.01  # B.3 line 35: #define threshold 0.01, setDistanceThreshold
    crop: CropBox | None = CropBox()  # noqa: RUF009 - frozen, immutable; B.3 lines 57-70; None = no crop
    confidence: float = 0.99  # probability of drawing one all-inlier sample (PCL's default 0.99)
    max_iterations: int = 1000  # PCL's SACSegmentation default (B.3 does not set it)
    refine: bool = True  # B.3 line 87: setOptimizeCoefficients(true), least-squares refit on the inliers
    reference_normal: tuple[float, float, float] | None = None  # B.2 line 7: referenceVector (MATLAB variant)
    max_angle_deg: float | None = None  # B.2 line 8: maxAngularDistance

    def __post_init__(self) -> None:
        check_positive(self.threshold_m, "PlaneConfig.threshold_m")
        if self.crop is not None and not isinstance(self.crop, CropBox):
            raise ConfigError(f"PlaneConfig.crop must be a CropBox or None, got {type(self.crop).__name__}")
        check_in_range(self.confidence, "PlaneConfig.confidence", 0.0, 1.0, low_open=True, high_open=True)
        m = self.max_iterations
        if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 1:
            raise ConfigError(f"PlaneConfig.max_iterations must be a whole number >= 1, got {m!r}")
        if (self.reference_normal is None) != (self.max_angle_deg is None):
            raise ConfigError("PlaneConfig.reference_normal and max_angle_deg must be given together (B.2)")
        if self.reference_normal is not None:
            ref = np.asarray(self.reference_normal, dtype=np.float64)
            if ref.shape != (3,) or not np.all(np.isfinite(ref)) or float(np.linalg.norm(ref)) < 1e-12:
                raise ConfigError(
                    f"PlaneConfig.reference_normal must be three finite numbers, not all zero, "
                    f"got {self.reference_normal!r}"
                )
            check_in_range(self.max_angle_deg, "PlaneConfig.max_angle_deg", 0.0, 90.0, low_open=True)

    @classmethod
    def matlab_b2(cls) -> PlaneConfig:
        """The MATLAB prototype of Appendix B.2: ``pcfitplane(pc, 0.10, [0 0 1], 5)``, no crop."""
        return cls(threshold_m=0.10, crop=None, reference_normal=(0.0, 0.0, 1.0), max_angle_deg=5.0)


def fit_plane(
    points: NDArray[np.floating],
    config: PlaneConfig = PlaneConfig(),
    rng: np.random.Generator | None = None,
) -> Plane:
    """Fit the dominant plane of a cloud in the camera frame (RANSAC + least-squares refit).

    ``points``: ``(H, W, 3)`` organized or ``(N, 3)``, float32 or float64,
    NaN allowed (never copied when C-contiguous).  ``rng`` seeds the random
    sampling (default: a fixed seed, so the fit is deterministic).

    Returns a :class:`~vinerow.records.Plane` with the normal towards the
    sensor origin (``offset_m >= 0``), the inlier count at
    ``config.threshold_m``, the number of finite points inside the crop box
    and the inlier RMS distance.

    Raises :class:`~vinerow.errors.InvalidCloud` for a bad array or fewer
    than 3 usable points, :class:`~vinerow.errors.PlaneNotFound` when the
    points do not define a plane (collinear, coincident) or no hypothesis
    meets the angular constraint.
    """
    if not isinstance(config, PlaneConfig):
        raise ConfigError(f"config must be a PlaneConfig, got {type(config).__name__}")
    rows = as_point_rows(points)
    word = _DEFAULT_WORD if rng is None else int(rng.bit_generator.random_raw())
    seeds = _seeds(word)
    box = config.crop
    bounds = _bounds_array(box.bounds() if box is not None else NO_CROP_BOUNDS, rows.dtype.char)
    xs, ys, zs, m, center, census = _sample(rows, box, bounds, seeds)
    ref, cos_min = _reference(config)
    hyp = _ransac(xs, ys, zs, m, config, seeds[2], ref, cos_min)
    res = _refine_and_count(rows, bounds, xs, ys, zs, m, center, census, hyp, config, ref, cos_min)
    return _plane_from(res, rows, box, float(config.threshold_m))


# The steps pass plain arrays and tuples, not a record of the sample: a fit of a small cloud costs some 30 us,
# and building and reading a named tuple or a dataclass per fit adds microseconds to that.
_SampleColumns = tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.float32], int, NDArray[np.float64], bool]


def _sample(
    rows: NDArray[np.floating], box: CropBox | None, bounds: NDArray[np.floating], seeds: tuple[int, int, int, int]
) -> _SampleColumns:
    """Step 1: a strided sample of the points inside the box (every k-th inside point when too few land in it).

    Returns the ``m`` sampled points as float32 columns ``xs, ys, zs``, their centroid, and whether the full
    passes should first take a census of the blocks holding points inside the box (the box keeps little of a
    large cloud: the sample's kept fraction is small).
    """
    n_raw = rows.shape[0]
    stride = max(1, n_raw // SAMPLE_SIZE)
    buf = np.empty((-(-n_raw // stride), 3), dtype=np.float32)
    m = int(k.sample_strided(rows, bounds, stride, seeds[0], buf)) if n_raw else 0
    kept = m / buf.shape[0] if n_raw else 1.0  # fraction of the strata whose draw was inside the box
    inside_exact: int | None = m if stride == 1 else None
    if m < MIN_SAMPLE and stride > 1:
        inside = int(k.count_inside(rows.reshape(-1), bounds))
        inside_exact = inside
        step = max(1, inside // SAMPLE_SIZE)
        buf = np.empty((-(-inside // step), 3), dtype=np.float32)
        m = int(k.sample_every(rows, bounds, step, seeds[3] % step, buf)) if inside else 0
    if inside_exact is not None and inside_exact < 3:
        _raise_too_few(rows, box, inside_exact)
    xs = np.empty(m, np.float32)
    ys = np.empty(m, np.float32)
    zs = np.empty(m, np.float32)
    center = np.zeros(3)
    k.shuffle_to_columns(buf, m, seeds[1], xs, ys, zs, center)
    return xs, ys, zs, m, center, box is not None and stride > 1 and kept < CENSUS_BELOW


def _reference(config: PlaneConfig) -> tuple[NDArray[np.float64] | None, float]:
    """The unit reference normal and the cosine of the largest allowed angle to it (B.2), or (None, -2)."""
    ref: NDArray[np.float64] | None = None
    cos_min = -2.0
    if config.reference_normal is not None and config.max_angle_deg is not None:
        ref = np.asarray(config.reference_normal, dtype=np.float64)
        ref = ref / np.linalg.norm(ref)
        cos_min = math.cos(math.radians(config.max_angle_deg)) - 1e-12
    return ref, cos_min


def _ransac(
    xs: NDArray[np.float32],
    ys: NDArray[np.float32],
    zs: NDArray[np.float32],
    m: int,
    config: PlaneConfig,
    seed: int,
    ref: NDArray[np.float64] | None,
    cos_min: float,
) -> NDArray[np.float64]:
    """Step 2: the best hypothesis ``(a, b, c, d)`` of RANSAC on the sample; PlaneNotFound when there is none."""
    hyp = np.zeros(4)
    best, _iterations = k.ransac(
        xs,
        ys,
        zs,
        m,
        float(config.threshold_m),
        float(config.confidence),
        int(config.max_iterations),
        seed,
        ref if ref is not None else _NO_REF,
        cos_min,
        hyp,
        PREEMPT_BLOCK,
        PREEMPT_SIGMA,
    )
    if best == 0:
        if ref is not None:
            raise PlaneNotFound(
                f"no plane through 3 points has its normal within {config.max_angle_deg} deg of "
                f"{config.reference_normal} (or all points are collinear or coincident)"
            )
        raise PlaneNotFound(f"all {m} sampled points are collinear or coincident: they define no plane")
    return hyp


def _refine_and_count(
    rows: NDArray[np.floating],
    bounds: NDArray[np.floating],
    xs: NDArray[np.float32],
    ys: NDArray[np.float32],
    zs: NDArray[np.float32],
    m: int,
    center: NDArray[np.float64],
    census: bool,
    hyp: NDArray[np.float64],
    config: PlaneConfig,
    ref: NDArray[np.float64] | None,
    cos_min: float,
) -> NDArray[np.float64]:
    """Step 3: refine on the sample, then full passes (inliers of the hypothesis, refit, recount).

    With ``census``, one light pass first lists the blocks that hold a point
    inside the box and the two passes read only those (exact: the other
    blocks add nothing).  Returns the kernel's result row: plane (4), inlier
    count, inlier sum of squared distances, points inside, collinearity
    measure.
    """
    t = float(config.threshold_m)
    nb = -1
    if census:
        blocks = np.empty(-(-rows.shape[0] // CENSUS_BLOCK), np.int32)  # N / 32 bytes
        nb = int(k.census_blocks(rows.reshape(-1), bounds, CENSUS_BLOCK, blocks))
    else:
        blocks = np.empty(1, np.int32)
    res = np.zeros(8)
    k.refine_and_count(
        rows.reshape(-1), bounds, xs, ys, zs, m, hyp, t, center,
        ref if ref is not None else _NO_REF, cos_min, bool(config.refine), res, blocks, nb, CENSUS_BLOCK,
    )  # fmt: skip
    return res


def _plane_from(res: NDArray[np.float64], rows: NDArray[np.floating], box: CropBox | None, t: float) -> Plane:
    """The :class:`Plane` of the kernel's result row (normal towards the sensor), or the error it shows."""
    inside = int(res[6])
    if inside < 3:  # the sample said otherwise; cannot happen, but never return a made-up plane
        _raise_too_few(rows, box, inside)
    count = int(res[4])
    if res[7] < _COLLINEAR_Q:
        raise PlaneNotFound(f"the {count} points near the best plane are collinear or coincident: they define no plane")
    if count < 3:
        raise PlaneNotFound(f"no consensus: the best plane has only {count} inliers at {t} m")
    plane = res[:4]
    sr2 = float(res[5])
    a, b, c, offset = float(plane[0]), float(plane[1]), float(plane[2]), float(plane[3])
    inv = 1.0 / math.sqrt(a * a + b * b + c * c)
    if offset < 0:
        inv, offset = -inv, -offset
    normal = np.array((a * inv, b * inv, c * inv))
    rms = math.sqrt(max(sr2, 0.0) / count)
    return Plane(normal=normal, offset_m=offset, inliers=count, points=inside, rms_m=rms)


def _raise_too_few(rows: NDArray[np.floating], box: CropBox | None, inside: int) -> None:
    finite = int(np.count_nonzero(np.isfinite(rows).all(axis=1)))
    if finite == 0:
        raise InvalidCloud(f"point cloud has no finite points ({rows.shape[0]} points, all NaN or infinite)")
    if finite < 3:
        raise InvalidCloud(f"point cloud has only {finite} finite points; a plane needs at least 3")
    if box is None:
        raise InvalidCloud(f"point cloud has only {inside} usable points; a plane needs at least 3")
    raise InvalidCloud(
        f"crop box x {box.x_m} y {box.y_m} z {box.z_m} m leaves {inside} of {finite} finite points; "
        "a plane needs at least 3"
    )


def warm_up(dtype: type[np.floating] = np.float32, readonly: bool = False) -> None:
    """Load (or compile) every kernel for clouds of ``dtype``, so that the first real frame is not slowed.

    With ``cache=True`` the compiled code is read from ``__pycache__``
    (a few hundred ms on first use in a process; compiling them the first
    time takes about 10 s for float32 and float64 together).  Call it once
    before timing or before the first frame.  Read-only arrays (for example
    ``numpy.frombuffer`` over a message's bytes) are a separate numba type
    with their own compiled code: pass ``readonly=True`` if the frames come
    that way (the first compile of those takes about 8 s more).
    """
    rng = np.random.default_rng(0)
    grid = np.stack(np.meshgrid(np.linspace(-1, 1, 48), np.linspace(-1, 1, 48)), axis=-1).reshape(-1, 2)
    pts = np.column_stack([grid, 2.0 + 0.001 * rng.standard_normal(grid.shape[0])]).astype(dtype)
    rows = np.ascontiguousarray(np.tile(pts, (4, 1)))  # 9216 points: the strided and the sparse sample paths
    variants = [rows]
    if readonly:
        frozen = rows.copy()
        frozen.flags.writeable = False
        variants.append(frozen)
    for cloud in variants:
        fit_plane(cloud[: pts.shape[0]], PlaneConfig(crop=None), rng)
        fit_plane(cloud, PlaneConfig(crop=None), rng)
        fit_plane(cloud, PlaneConfig(crop=CropBox(z_m=(1.99, 2.01), y_m=(-0.1, 0.1), x_m=(-0.1, 0.1))), rng)
        fit_plane(cloud, PlaneConfig(refine=False, crop=None), rng)
