"""Exact kinematics of the thesis 4WD-4WS robot in its four steering modes.

Frame: ``base_link`` at the geometric centre of the four wheel contact points,
x forward, y left (REP 103).  Wheel order everywhere is the thesis encoder
order RL, RR, FR, FL (Appendix B.6 ``enc topic [time stamp, RL, RR, FR, FL]``).

Every mode is a one-degree-of-freedom motion about an instantaneous centre of
rotation (ICR), scaled by ``DriveCommand.speed_mps``:

- 2wd, steering ``delta`` (front wheels only): ICR on the rear-axle line,
  ``c = (-L/2, R)`` with ``R = sign(delta) (T/2 + L / tan|delta|)``; ``delta``
  is the angle of the *inner* front wheel, so full lock (30 deg) puts the ICR
  exactly where Appendix B.6 puts it (``cir2wd[1] = width/2 + depth tan(90-30)``).
  ``speed_mps`` is the forward speed ``vx`` of base_link, ``wz = vx / R`` and
  ``vy = wz L / 2`` (the centre lies ahead of the rear axle).
- 4wd, rear wheels steering in counter-phase: ICR on the centre line,
  ``c = (0, R)`` with ``R = sign(delta) (T/2 + (L/2) / tan|delta|)`` (B.6
  ``cir4wd``); ``vx = speed``, ``vy = 0``, ``wz = vx / R``.
- side: all wheels at +90 deg; ``vy = speed`` (towards +y).
- circ: wheels tangent to the circle through the four wheels, radius
  ``r = sqrt(T^2 + L^2)/2`` (B.6 ``diag``); ``wz = speed / r`` (speed is the
  rim speed, counter-clockwise positive).

Each wheel then rolls at the speed of its contact point projected on its
rolling direction: ``u_i = e_i . (v + wz z x p_i)`` (pure rolling, no side
slip); wheel angles are folded into (-90, 90] deg, so a wheel rolling
"backwards" has a negative speed.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from vinerow.config import RobotGeometry
from vinerow.errors import VehicleError
from vinerow.records import DriveCommand, SteeringMode

FloatArray = NDArray[np.float64]

WHEEL_NAMES: tuple[str, str, str, str] = ("RL", "RR", "FR", "FL")  # B.6 encoder order


def wheel_positions(geometry: RobotGeometry) -> FloatArray:
    """(4, 2) contact points in base_link, order RL, RR, FR, FL."""
    hx, hy = geometry.wheelbase_m / 2.0, geometry.track_m / 2.0
    return np.array([[-hx, hy], [-hx, -hy], [hx, -hy], [hx, hy]], dtype=np.float64)


def steer_limit_rad(geometry: RobotGeometry) -> float:
    """The mechanical steering angle (B.6 ``steerang = pi/6``) in radians."""
    return math.radians(geometry.steering_angle_deg)


def circ_radius_m(geometry: RobotGeometry) -> float:
    """Distance of each wheel from the centre, B.6 ``diag = sqrt(0.58**2 + 0.75**2)/2``."""
    return math.hypot(geometry.track_m, geometry.wheelbase_m) / 2.0


def _effective_base_m(mode: SteeringMode, geometry: RobotGeometry) -> float:
    if mode is SteeringMode.TWO_WD:
        return geometry.wheelbase_m
    if mode is SteeringMode.FOUR_WD:
        return geometry.wheelbase_m / 2.0
    raise VehicleError(f"steering angle is only defined in 2wd and 4wd, not {mode.value}")


def clip_steer(steer_rad: float, geometry: RobotGeometry) -> float:
    if not math.isfinite(steer_rad):
        raise VehicleError(f"steering angle must be finite, got {steer_rad!r}")
    lim = steer_limit_rad(geometry)
    return min(lim, max(-lim, steer_rad))


def turn_radius_m(mode: SteeringMode, steer_rad: float, geometry: RobotGeometry) -> float:
    """Signed y of the ICR in 2wd/4wd (positive: turning left); ``inf`` when straight."""
    steer = clip_steer(steer_rad, geometry)
    if steer == 0.0:
        return math.inf
    base = _effective_base_m(mode, geometry)
    return math.copysign(geometry.track_m / 2.0 + base / math.tan(abs(steer)), steer)


def icr(mode: SteeringMode, steer_rad: float, geometry: RobotGeometry) -> tuple[float, float] | None:
    """Instantaneous centre of rotation in base_link, or None when the motion is a pure translation."""
    if mode is SteeringMode.CIRC:
        return (0.0, 0.0)
    if mode is SteeringMode.SIDE:
        return None
    radius = turn_radius_m(mode, steer_rad, geometry)
    if math.isinf(radius):
        return None
    cx = -geometry.wheelbase_m / 2.0 if mode is SteeringMode.TWO_WD else 0.0
    return (cx, radius)


def unit_twist(mode: SteeringMode, steer_rad: float, geometry: RobotGeometry) -> tuple[float, float, float]:
    """Body twist (vx, vy, wz) per unit of ``DriveCommand.speed_mps`` in this mode and steering."""
    if mode is SteeringMode.SIDE:
        return (0.0, 1.0, 0.0)
    if mode is SteeringMode.CIRC:
        return (0.0, 0.0, 1.0 / circ_radius_m(geometry))
    radius = turn_radius_m(mode, steer_rad, geometry)
    if math.isinf(radius):
        return (1.0, 0.0, 0.0)
    wz = 1.0 / radius
    vy = wz * geometry.wheelbase_m / 2.0 if mode is SteeringMode.TWO_WD else 0.0
    return (1.0, vy, wz)


def body_twist(drive: DriveCommand, geometry: RobotGeometry) -> tuple[float, float, float]:
    """Body twist (vx_mps, vy_mps, wz_radps) the robot has when it obeys ``drive`` exactly."""
    if drive.transitioning:
        return (0.0, 0.0, 0.0)
    if not math.isfinite(drive.speed_mps):
        raise VehicleError(f"DriveCommand.speed_mps must be finite, got {drive.speed_mps!r}")
    ux, uy, uw = unit_twist(drive.mode, drive.steer_rad, geometry)
    s = drive.speed_mps
    return (ux * s, uy * s, uw * s)


def fold_angle(angle_rad: float) -> float:
    """Fold a rolling direction into a wheel angle in (-pi/2, pi/2]."""
    a = math.atan2(math.sin(angle_rad), math.cos(angle_rad))
    if a > math.pi / 2 + 1e-12:
        a -= math.pi
    elif a <= -math.pi / 2 + 1e-12:
        a += math.pi
    return a


def wheel_angles(mode: SteeringMode, steer_rad: float, geometry: RobotGeometry) -> FloatArray:
    """(4,) steering angle of each wheel (RL, RR, FR, FL), radians, positive to the left."""
    if mode is SteeringMode.SIDE:
        return np.full(4, math.pi / 2.0)
    centre = icr(mode, steer_rad, geometry)
    if centre is None:
        return np.zeros(4)
    cx, cy = centre
    out = np.empty(4)
    for i, (px, py) in enumerate(wheel_positions(geometry)):
        # rolling direction is perpendicular to (p - c): z x (p - c) = (-(py - cy), px - cx)
        out[i] = fold_angle(math.atan2(px - cx, cy - py))
    return out


def rolling_speeds(twist: tuple[float, float, float], angles_rad: FloatArray, geometry: RobotGeometry) -> FloatArray:
    """(4,) contact-point speed along each wheel's rolling direction for a body twist, m/s."""
    vx, vy, wz = twist
    pos = wheel_positions(geometry)
    cvx = vx - wz * pos[:, 1]
    cvy = vy + wz * pos[:, 0]
    angles = np.asarray(angles_rad, dtype=np.float64)
    return np.cos(angles) * cvx + np.sin(angles) * cvy


def wheel_commands(drive: DriveCommand, geometry: RobotGeometry) -> tuple[FloatArray, FloatArray]:
    """Wheel angles (rad) and rim speeds (m/s) that realise ``drive`` exactly (pure rolling)."""
    angles = wheel_angles(drive.mode, drive.steer_rad, geometry)
    return angles, rolling_speeds(body_twist(drive, geometry), angles, geometry)


def fit_twist(
    angles_rad: FloatArray, ground_speeds_mps: FloatArray, geometry: RobotGeometry
) -> tuple[float, float, float]:
    """Least-squares body twist from the four wheel ground velocities ``u_i (cos a_i, sin a_i)``.

    Solves the eight equations ``v + wz z x p_i = u_i e_i`` in (vx, vy, wz).
    The wheel positions are symmetric about the centre, so the normal
    equations decouple: ``v`` is the mean wheel velocity and
    ``wz = sum(p x g) / sum(|p|^2)``.  With equal, consistent speeds this is
    exact; unequal slips give the yaw drift of a real robot.
    """
    angles = np.asarray(angles_rad, dtype=np.float64)
    speeds = np.asarray(ground_speeds_mps, dtype=np.float64)
    if angles.shape != (4,) or speeds.shape != (4,):
        raise VehicleError("fit_twist needs four wheel angles and four wheel speeds")
    gx = speeds * np.cos(angles)
    gy = speeds * np.sin(angles)
    pos = wheel_positions(geometry)
    vx = float(gx.mean())
    vy = float(gy.mean())
    wz = float(np.sum(pos[:, 0] * gy - pos[:, 1] * gx) / np.sum(pos * pos))
    return (vx, vy, wz)


def steer_for_twist(
    mode: SteeringMode, vx_mps: float, wz_radps: float, geometry: RobotGeometry
) -> tuple[float, bool]:
    """Steering angle that makes the robot turn at ``wz`` while driving at ``vx`` in 2wd/4wd.

    vinerow's extension (the thesis steers bang-bang at 30 deg): the wanted
    ICR distance is ``R = vx / wz`` and the inner front wheel angle is
    ``atan(L_eff / (|R| - T/2))`` with ``L_eff = L`` (2wd) or ``L/2`` (4wd),
    clipped to the steering limit.  For a narrow robot this is the bicycle
    model ``atan(wz L / vx)`` (4wd: ``atan(wz L / (2 vx))``); the exact form
    keeps ``wz`` right for the real track.  Returns ``(steer_rad, clipped)``.
    """
    base = _effective_base_m(mode, geometry)
    if not (math.isfinite(vx_mps) and math.isfinite(wz_radps)):
        raise VehicleError("steer_for_twist needs finite vx and wz")
    if wz_radps == 0.0 or vx_mps == 0.0:
        return 0.0, False
    radius = vx_mps / wz_radps
    lim = steer_limit_rad(geometry)
    lateral = abs(radius) - geometry.track_m / 2.0
    steer = math.pi / 2 if lateral <= 0.0 else math.atan(base / lateral)
    clipped = steer > lim
    return math.copysign(min(steer, lim), radius), clipped
