"""Four wheels on (possibly different) soils: the body twist where the wheel-soil forces balance the inertia.

:class:`SimRobot` (``soil_model="force"``) calls :func:`solve_twist` once
per physics step when any wheel is on a deformable soil.  The motors hold
each wheel's rim speed ``W_i = r omega_i`` (speed control, as the thesis
robot's drives); the unknown is the body twist ``u = (v_x, v_y, w_z)``.  For
a trial ``u`` each wheel's contact point moves with

    v_i = (v_x - w_z y_i, v_y + w_z x_i),  v_long = v_i . e_i,  v_lat = v_i . e_i^perp

(``e_i`` the wheel's rolling direction at its steering angle), which gives
its realised longitudinal slip ``s_i = 1 - v_long / W_i`` (driving; the skid
form ``W_i / v_long - 1`` braking) and its slip angle
``beta_i = atan2(v_lat, v_long)``.  The Wong-Reece model
(:func:`vinerow.terramechanics.wheel.wheel_forces`) gives the drawbar pull
(compaction resistance included), the lateral force (side shear plus
bulldozing of the soil pushed sideways by the sunk wheel) and the driving
torque at that slip and slip angle.  The twist of the step solves the
implicit-Euler balance

    sum_i F_i(u) + F_ext = M (u - u_prev) / dt,   M = diag(m, m, I_z)

(3 equations, damped Newton with a finite-difference Jacobian, warm-started
from the previous twist; at constant commands this is the quasi-static
balance ``sum F_i = 0``).  So the slip each wheel reports is exactly the slip
of its own ground velocity: a wheel on soft soil beside wheels on firm ground
is dragged along by them instead of being given a slip the rigid body cannot
realise.  Side mode (wheels at 90 deg) and circ mode (wheels tangent) roll
their wheels like any other mode; any velocity across a wheel meets the
lateral shear and bulldozing resistance.

Firm (rigid) ground under a wheel is a stiff linear contact (no sinkage, the
wheel rolls without slip up to ``FIRM_STIFFNESS`` N per m/s of slip
velocity); a wheel on a soil that cannot carry its load (``SoilError``) is
sunk to the axle and held like a locked wheel (the robot is stuck unless the
others drag it out).  Below ``ACTIVATION_MPS`` of wheel or ground speed the
forces fade out linearly so a robot at rest feels no motion resistance.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from vinerow.errors import SimulationError, SoilError

if TYPE_CHECKING:
    from vinerow.terramechanics.soils import Soil

FloatArray = NDArray[np.float64]

ACTIVATION_MPS = 0.02  # forces fade in over this wheel / ground speed (no resistance at rest)
FIRM_STIFFNESS = 50.0  # N per (m/s) of slip velocity per newton of wheel load on rigid ground
MAX_SLIP_ANGLE_RAD = math.radians(85.0)  # beyond it the wheel slides sideways: forces saturate
_FD_STEP = 1e-6
_MAX_ITER = 6


@dataclass(frozen=True)
class WheelSoilState:
    """Per-wheel values (order RL, RR, FR, FL) at the solved twist."""

    twist: tuple[float, float, float]
    slip: FloatArray  # realised longitudinal slip in [-1, 1]
    slip_angle_rad: FloatArray
    ground_speed_mps: FloatArray  # contact-point velocity along the rolling direction
    sinkage_m: FloatArray
    torque_nm: FloatArray  # soil's resisting torque on the wheel = motor torque in steady spin
    drawbar_pull_n: FloatArray  # along the wheel heading
    lateral_force_n: FloatArray
    stuck: NDArray[np.bool_]  # the soil cannot carry the wheel
    iterations: int
    residual_n: float


def _slips(rim: FloatArray, v_long: FloatArray, v_lat: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(direction sign, slip, slip angle) of each wheel, in the direction the wheel drives."""
    d = np.where(np.abs(rim) >= 1e-9, np.sign(rim), np.where(v_long < 0.0, -1.0, 1.0))
    w, v, lat = d * rim, d * v_long, d * v_lat
    eps = 1e-9
    driving = w >= v
    s = np.where(driving, (w - v) / np.maximum(w, eps), (w - v) / np.maximum(v, eps))
    s = np.clip(s, -1.0, 1.0)
    beta = np.arctan2(lat, np.maximum(np.maximum(v, 0.0), eps))
    beta = np.clip(beta, -MAX_SLIP_ANGLE_RAD, MAX_SLIP_ANGLE_RAD)
    return d, s, beta


class WheelSoilSolver:
    """Holds the soil model and the warm starts (sinkage per wheel) between steps."""

    def __init__(self, radius_m: float, width_m: float, loads_n: FloatArray, positions_m: FloatArray,
                 mass_kg: float, yaw_inertia_kg_m2: float) -> None:
        from vinerow.terramechanics.wheel import wheel_forces

        self._forces = wheel_forces
        self.r = float(radius_m)
        self.b = float(width_m)
        self.loads = np.asarray(loads_n, dtype=np.float64)
        self.pos = np.asarray(positions_m, dtype=np.float64)
        self.mass = np.array([mass_kg, mass_kg, yaw_inertia_kg_m2], dtype=np.float64)
        self._sink_guess = np.zeros(4)
        self._jac: FloatArray | None = None

    # -------------------------------------------------------- wheel forces
    def _wheel_values(
        self, soils: Sequence[Soil | None], rim: FloatArray, angles: FloatArray, u: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray,
               NDArray[np.bool_]]:
        """(body force x, y, moment z) per wheel and the per-wheel slip, angle, speeds, sinkage, torque, stuck."""
        vx = u[0] - u[2] * self.pos[:, 1]
        vy = u[1] + u[2] * self.pos[:, 0]
        c, s_ = np.cos(angles), np.sin(angles)
        v_long = vx * c + vy * s_
        v_lat = -vx * s_ + vy * c
        d, slip, beta = _slips(rim, v_long, v_lat)
        act = np.minimum(1.0, np.maximum(np.abs(rim), np.hypot(v_long, v_lat)) / ACTIVATION_MPS)
        dp = np.zeros(4)
        lat = np.zeros(4)
        torque = np.zeros(4)
        mz = np.zeros(4)
        sink = np.zeros(4)
        stuck = np.zeros(4, dtype=bool)
        groups: dict[int, list[int]] = {}
        for i, soil in enumerate(soils):
            if soil is None:
                k = FIRM_STIFFNESS * self.loads[i]
                dp[i] = k * (rim[i] - v_long[i])
                lat[i] = -k * v_lat[i]
                torque[i] = self.r * dp[i]
            else:
                groups.setdefault(id(soil), []).append(i)
        for idx in groups.values():
            soil = soils[idx[0]]
            assert soil is not None
            ii = np.array(idx)
            guess = self._sink_guess[ii]
            try:
                f = self._forces(soil, self.r, self.b, self.loads[ii], slip[ii], slip_angle_rad=beta[ii],
                                 sinkage_guess_m=guess if bool(np.all(guess > 0.0)) else None)
                dp[ii] = d[ii] * f.drawbar_pull_n * act[ii]
                lat[ii] = d[ii] * f.lateral_force_n * act[ii]
                torque[ii] = d[ii] * f.torque_nm * act[ii]
                mz[ii] = d[ii] * f.steering_torque_nm * act[ii]
                sink[ii] = f.sinkage_m
            except SoilError:
                for i in idx:  # one wheel at a time: find which cannot be carried
                    try:
                        f = self._forces(soil, self.r, self.b, float(self.loads[i]), float(slip[i]),
                                         slip_angle_rad=float(beta[i]))
                    except SoilError:
                        k = FIRM_STIFFNESS * self.loads[i]  # sunk to the axle: held like a locked wheel
                        dp[i] = -k * v_long[i]
                        lat[i] = -k * v_lat[i]
                        torque[i] = 0.0
                        sink[i] = self.r
                        stuck[i] = True
                        continue
                    dp[i] = d[i] * float(f.drawbar_pull_n) * act[i]
                    lat[i] = d[i] * float(f.lateral_force_n) * act[i]
                    torque[i] = d[i] * float(f.torque_nm) * act[i]
                    mz[i] = d[i] * float(f.steering_torque_nm) * act[i]
                    sink[i] = float(f.sinkage_m)
        fx = dp * c - lat * s_
        fy = dp * s_ + lat * c
        m = self.pos[:, 0] * fy - self.pos[:, 1] * fx + mz
        body = np.stack([fx, fy, m])
        slip_out = np.where(stuck, np.where(np.abs(rim) > 1e-9, 1.0, 0.0), slip * (act > 0))
        return body, slip_out, beta, v_long, sink, torque, np.stack([dp, lat]), stuck

    def _residual(self, soils: Sequence[Soil | None], rim: FloatArray, angles: FloatArray, u: FloatArray,
                  u_prev: FloatArray, dt_s: float, external: FloatArray) -> FloatArray:
        body = self._wheel_values(soils, rim, angles, u)[0]
        res: FloatArray = body.sum(axis=1) + external - self.mass * (u - u_prev) / dt_s
        return res

    def solve(
        self,
        soils: Sequence[Soil | None],
        rim_mps: FloatArray,
        angles_rad: FloatArray,
        twist_prev: tuple[float, float, float],
        dt_s: float,
        external_n: tuple[float, float, float] = (0.0, 0.0, 0.0),
        guess: tuple[float, float, float] | None = None,
    ) -> WheelSoilState:
        """The twist of this step and each wheel's slip, sinkage and torque there."""
        rim = np.asarray(rim_mps, dtype=np.float64)
        angles = np.asarray(angles_rad, dtype=np.float64)
        u_prev = np.array(twist_prev, dtype=np.float64)
        ext = np.array(external_n, dtype=np.float64)
        u = np.array(guess if guess is not None else twist_prev, dtype=np.float64)
        scale = np.array([1.0, 1.0, 1.0 / max(np.abs(self.pos).max(), 1e-3)])  # moments in force units
        r = self._residual(soils, rim, angles, u, u_prev, dt_s, ext)
        norm = float(np.linalg.norm(r * scale))
        tol = 1e-4 * float(self.loads.sum())  # 0.06 N on the thesis robot: 1 mm/s^2 of acceleration
        it = 0
        fresh = False  # the Jacobian of the previous step is reused until it stops converging fast
        while it < _MAX_ITER and norm > tol:
            it += 1
            if self._jac is None or (not fresh and it > 1):
                jac = np.empty((3, 3))
                for k in range(3):
                    up = u.copy()
                    up[k] += _FD_STEP
                    jac[:, k] = (self._residual(soils, rim, angles, up, u_prev, dt_s, ext) - r) / _FD_STEP
                self._jac, fresh = jac, True
            try:
                step = np.linalg.solve(self._jac, -r)
            except np.linalg.LinAlgError:
                step = np.linalg.lstsq(self._jac, -r, rcond=None)[0]
            lam = 1.0
            for _ in range(5):
                trial = u + lam * step
                rt = self._residual(soils, rim, angles, trial, u_prev, dt_s, ext)
                nt = float(np.linalg.norm(rt * scale))
                if nt < norm:
                    break
                lam *= 0.5
            else:
                if fresh:
                    break  # no descent even with a fresh Jacobian: the best twist found
                self._jac = None
                continue
            if nt > 0.3 * norm and not fresh:
                self._jac = None  # slow: refresh the Jacobian next iteration
            u, r, norm = trial, rt, nt
        if not np.all(np.isfinite(u)):
            raise SimulationError(f"wheel-soil force balance diverged (twist {u.tolist()})")
        _, slip, beta, v_long, sink, torque, forces, stuck = self._wheel_values(soils, rim, angles, u)
        self._sink_guess = np.where(sink > 0.0, sink, self._sink_guess)
        return WheelSoilState((float(u[0]), float(u[1]), float(u[2])), slip, beta, v_long, sink, torque,
                              forces[0], forces[1], stuck, it, norm)


def realised_slip(
    rim_mps: FloatArray, angles_rad: FloatArray, positions_m: FloatArray, twist: tuple[float, float, float]
) -> FloatArray:
    """Each wheel's slip ``1 - v_i / (r omega_i)`` of its contact velocity along its rolling direction."""
    vx = twist[0] - twist[2] * positions_m[:, 1]
    vy = twist[1] + twist[2] * positions_m[:, 0]
    c, s = np.cos(angles_rad), np.sin(angles_rad)
    rim = np.asarray(rim_mps, dtype=np.float64)
    v_long = vx * c + vy * s
    slip = _slips(rim, v_long, -vx * s + vy * c)[1]
    out: FloatArray = np.where(np.maximum(np.abs(rim), np.abs(v_long)) < 1e-9, 0.0, slip)
    return out
