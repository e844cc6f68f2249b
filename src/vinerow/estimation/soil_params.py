"""Dominant soil parameter estimation (thesis chapter 2.2.3): sinkage exponent n and friction angle phi.

The thesis follows [34]: of the Wong-Reece parameters only two dominate the
wheel-soil forces, the sinkage exponent ``n`` (normal stress) and the
internal friction angle ``phi`` (shear stress); the others are set to
empirical values.  From measured wheel torque, sinkage and slip (and the
known wheel load) vinerow estimates ``(n, phi)`` two ways:

* :func:`estimate_dominant_params`: batch weighted least squares (scipy's
  trust-region reflective ``least_squares`` with bounds) over a window of
  samples, residuals ``(z_model - z)/sigma_z`` and ``(T_model - T)/sigma_T``;
  the covariance is ``(J^T J)^-1`` at the optimum.
* :class:`DominantParamFilter`: the online form, an extended Kalman filter on
  the random-walk state ``(n, phi)`` with the same measurement model and a
  finite-difference Jacobian.  In the spirit of [34]'s error-tolerant switched
  robust EKF it switches to a robust update (measurement noise inflated by
  the normalised innovation) when an innovation is implausible, so a bad
  sample (a stone, a torque spike) does not throw the estimate away.

The wheel model is passed in as ``predict(n, phi_deg, loads_n, slips) ->
(sinkage_m, torque_nm)`` (estimation may not import terramechanics, which is
the same layer); a ``functools.partial`` around
``vinerow.terramechanics.wheel.wheel_forces`` with the other parameters
fixed is the usual choice.  A predictor may raise a VinerowError (the soil
cannot carry the load at these parameters); that point then costs a large
residual.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vinerow.errors import ConfigError, EstimationError, VinerowError

FloatArray = NDArray[np.float64]
Predictor = Callable[[float, float, FloatArray, FloatArray], tuple[ArrayLike, ArrayLike]]

N_BOUNDS = (0.05, 2.5)  # sinkage exponents of Wong's table span 0.11 (clay) .. 1.6 (snow)
PHI_BOUNDS_DEG = (1.0, 55.0)
_PENALTY = 1e3  # residual of a sample the model cannot evaluate


@dataclass(frozen=True)
class DominantParams:
    n: float
    phi_deg: float
    covariance: FloatArray  # 2x2 of (n, phi_deg)
    residual_rms: float  # RMS of the normalised residuals (about 1 when the noise model is right)
    evaluations: int

    @property
    def std_n(self) -> float:
        return float(math.sqrt(max(self.covariance[0, 0], 0.0)))

    @property
    def std_phi_deg(self) -> float:
        return float(math.sqrt(max(self.covariance[1, 1], 0.0)))


def _measurements(
    loads_n: ArrayLike, slips: ArrayLike, torque_nm: ArrayLike, sinkage_m: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    arrays = [np.asarray(a, dtype=np.float64).reshape(-1) for a in (loads_n, slips, torque_nm, sinkage_m)]
    size = arrays[0].size
    if size == 0:
        raise EstimationError("no samples")
    if any(a.size != size for a in arrays):
        raise EstimationError(f"loads, slips, torques and sinkages differ in length: {[a.size for a in arrays]}")
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise EstimationError("samples must be finite")
    return arrays[0], arrays[1], arrays[2], arrays[3]


def _check_std(sinkage_std_m: float, torque_std_nm: float) -> None:
    for name, v in (("sinkage_std_m", sinkage_std_m), ("torque_std_nm", torque_std_nm)):
        if not (math.isfinite(v) and v > 0):
            raise ConfigError(f"{name} must be a positive number, got {v!r}")


def _check_initial(initial: tuple[float, float]) -> None:
    n0, phi0 = initial
    if not (N_BOUNDS[0] <= n0 <= N_BOUNDS[1] and PHI_BOUNDS_DEG[0] <= phi0 <= PHI_BOUNDS_DEG[1]):
        raise ConfigError(f"initial (n, phi_deg) must be within {N_BOUNDS} x {PHI_BOUNDS_DEG}, got {initial!r}")


def _predict_safe(
    predict: Predictor, n: float, phi: float, loads: FloatArray, slips: FloatArray
) -> tuple[FloatArray, FloatArray] | None:
    try:
        z, t = predict(n, phi, loads, slips)
    except VinerowError:
        return None
    z_arr = np.asarray(z, dtype=np.float64).reshape(-1)
    t_arr = np.asarray(t, dtype=np.float64).reshape(-1)
    if not (np.all(np.isfinite(z_arr)) and np.all(np.isfinite(t_arr))):
        return None
    return z_arr, t_arr


def estimate_dominant_params(
    predict: Predictor,
    loads_n: ArrayLike,
    slips: ArrayLike,
    torque_nm: ArrayLike,
    sinkage_m: ArrayLike,
    *,
    initial: tuple[float, float] = (1.0, 25.0),
    sinkage_std_m: float = 5e-4,
    torque_std_nm: float = 0.1,
) -> DominantParams:
    """Batch least-squares estimate of (n, phi_deg) from a window of wheel samples."""
    from scipy.optimize import least_squares

    loads, slip, torque, sinkage = _measurements(loads_n, slips, torque_nm, sinkage_m)
    _check_std(sinkage_std_m, torque_std_nm)
    _check_initial(initial)
    if np.any(loads <= 0) or np.any(np.abs(slip) > 1):
        raise EstimationError("loads must be > 0 and slips in [-1, 1]")
    count = [0]

    def residuals(theta: FloatArray) -> FloatArray:
        count[0] += 1
        pred = _predict_safe(predict, float(theta[0]), float(theta[1]), loads, slip)
        if pred is None:
            return np.full(2 * loads.size, _PENALTY)
        z, t = pred
        return np.concatenate(((z - sinkage) / sinkage_std_m, (t - torque) / torque_std_nm))

    sol = least_squares(
        residuals,
        np.array(initial, dtype=np.float64),
        bounds=([N_BOUNDS[0], PHI_BOUNDS_DEG[0]], [N_BOUNDS[1], PHI_BOUNDS_DEG[1]]),
        x_scale=np.array([0.1, 2.0]),
        diff_step=1e-6,
        xtol=1e-10,
        ftol=1e-10,
        max_nfev=200,
    )
    jac = np.asarray(sol.jac, dtype=np.float64)
    cov: FloatArray
    try:
        cov = np.asarray(np.linalg.inv(jac.T @ jac), dtype=np.float64)
    except np.linalg.LinAlgError:
        cov = np.full((2, 2), math.inf)
    res = np.asarray(sol.fun, dtype=np.float64)
    if np.all(res == _PENALTY):
        raise EstimationError("the wheel model cannot be evaluated anywhere near the initial parameters")
    return DominantParams(float(sol.x[0]), float(sol.x[1]), cov, float(np.sqrt(np.mean(res**2))), count[0])


class DominantParamFilter:
    """Online EKF on (n, phi_deg) with a robust (innovation-gated) switch, one wheel sample per step."""

    def __init__(
        self,
        predict: Predictor,
        *,
        initial: tuple[float, float] = (1.0, 25.0),
        initial_std: tuple[float, float] = (0.4, 10.0),
        walk_std_per_step: tuple[float, float] = (1e-3, 0.02),
        sinkage_std_m: float = 5e-4,
        torque_std_nm: float = 0.1,
        gate: float = 9.21,  # chi-square 99 % with 2 degrees of freedom
        max_gated: int = 3,
    ) -> None:
        _check_std(sinkage_std_m, torque_std_nm)
        _check_initial(initial)
        if not all(math.isfinite(v) and v > 0 for v in (*initial_std, *walk_std_per_step, gate)):
            raise ConfigError("initial_std, walk_std_per_step and gate must be positive")
        self._predict = predict
        self.x = np.array(initial, dtype=np.float64)
        self.p = np.diag(np.square(np.array(initial_std, dtype=np.float64)))
        self._q = np.diag(np.square(np.array(walk_std_per_step, dtype=np.float64)))
        self._r = np.diag([sinkage_std_m**2, torque_std_nm**2])
        self._gate = gate
        self.robust_updates = 0
        self._gated_in_row = 0
        self._max_gated = int(max_gated)

    @property
    def estimate(self) -> DominantParams:
        return DominantParams(float(self.x[0]), float(self.x[1]), self.p.copy(), math.nan, 0)

    def _h(self, theta: FloatArray, load: FloatArray, slip: FloatArray) -> FloatArray | None:
        pred = _predict_safe(self._predict, float(theta[0]), float(theta[1]), load, slip)
        if pred is None:
            return None
        return np.array([pred[0][0], pred[1][0]])

    def step(self, load_n: float, slip: float, torque_nm: float, sinkage_m: float) -> DominantParams:
        """Fuse one measured (torque, sinkage) at a known load and slip."""
        loads, slips, torque, sinkage = _measurements(load_n, slip, torque_nm, sinkage_m)
        if loads.size != 1:
            raise EstimationError("DominantParamFilter.step takes one sample; use estimate_dominant_params for many")
        if loads[0] <= 0 or abs(slips[0]) > 1:
            raise EstimationError("load must be > 0 and slip in [-1, 1]")
        self.p = self.p + self._q
        h0 = self._h(self.x, loads, slips)
        if h0 is None:
            return self.estimate  # the model has no answer here: predict only
        jac = np.empty((2, 2))
        steps = (1e-4, 1e-3)
        for k in range(2):
            xp = self.x.copy()
            xp[k] += steps[k]
            hk = self._h(xp, loads, slips)
            if hk is None:
                return self.estimate
            jac[:, k] = (hk - h0) / steps[k]
        innov = np.array([sinkage[0], torque[0]]) - h0
        s_mat = jac @ self.p @ jac.T + self._r
        nis = float(innov @ np.linalg.solve(s_mat, innov))
        r_used = self._r
        if nis > self._gate and self._gated_in_row < self._max_gated:
            # robust mode: an implausible sample gets its noise inflated, so its update is small
            self.robust_updates += 1
            self._gated_in_row += 1
            r_used = self._r * (nis / self._gate) ** 2
            s_mat = jac @ self.p @ jac.T + r_used
        else:
            # optimal mode; also after max_gated implausible samples in a row, which means the
            # estimate (the model) is off, not the data: the error-tolerant switch of [34]
            self._gated_in_row = 0
        gain = self.p @ jac.T @ np.linalg.inv(s_mat)
        self.x = self.x + gain @ innov
        self.x = np.clip(self.x, [N_BOUNDS[0], PHI_BOUNDS_DEG[0]], [N_BOUNDS[1], PHI_BOUNDS_DEG[1]])
        ikh = np.eye(2) - gain @ jac
        self.p = ikh @ self.p @ ikh.T + gain @ r_used @ gain.T  # Joseph form
        return self.estimate
