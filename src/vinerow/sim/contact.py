"""The simulated robot's wheel-soil contact: from the wheels' rim speeds to the body twist, with the soil truth.

On firm ground (``soil_at`` gives None under every wheel) the body moves
with the twist the rim speeds command
(:func:`~vinerow.vehicle.kinematics.fit_twist`).  On soil the default
``soil_model="force"`` solves the body twist where the four wheels'
Wong-Reece forces (drawbar pull, lateral shear and bulldozing, at each
wheel's *realised* slip and slip angle) balance the body's inertia
(:mod:`vinerow.sim.wheel_soil`): each wheel's slip is then ``1 - v_i / (r
omega_i)`` of its own contact velocity, its torque and sinkage those of the
model there.  A wheel on a soil that cannot carry it is sunk to the axle
and held (stuck).  ``soil_model="kinematic"`` (and any custom
``slip_model``) is the simpler model: each wheel's ground speed is ``r omega
(1 - slip)`` with the equilibrium slip of its soil
(:func:`vinerow.terramechanics.wheel.equilibrium_slip`), the twist the
least-squares fit of the four; ``slip`` is that model slip,
``realised_slip`` what the fitted body actually does at each wheel.  Slips
are cached per (soil, wheel load) there.  At rest the sinkage is the
equilibrium one of the soil under each wheel, the slip zero.

``traction="redistribute"`` is a traction controller on the speed-driven
wheels (:meth:`WheelSoilContact.traction`): the rim speeds are re-split by
the previous step's slips, their sum kept, so a wheel slipping well above
the others is slowed and the others speed up.  ``tow_resistance_n`` is a
towed implement's drag along -x while moving forward.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from vinerow.errors import ConfigError, SimulationError, SoilError
from vinerow.records import FloatArray
from vinerow.vehicle.kinematics import fit_twist, wheel_positions

if TYPE_CHECKING:
    from vinerow.sim.robot import SimRobotConfig
    from vinerow.sim.wheel_soil import WheelSoilSolver
    from vinerow.terramechanics.soils import Soil

# (soil, wheel radius m, wheel width m, wheel load N) -> (slip in [0, 1], sinkage m)
SlipModel = Callable[["Soil", float, float, float], tuple[float, float]]
SoilAt = Callable[[float, float], "Soil | None"]
Twist = tuple[float, float, float]


def equilibrium_slip_model(soil: Soil, radius_m: float, width_m: float, load_n: float) -> tuple[float, float]:
    """The kinematic model's slip: the wheel's equilibrium slip and sinkage on flat ground, no extra resistance."""
    from vinerow.terramechanics.wheel import equilibrium_slip

    slip, sinkage = equilibrium_slip(soil, radius_m, width_m, load_n)
    return float(slip), float(sinkage)


class WheelSoilContact:
    """The four wheels on the ground (order RL, RR, FR, FL) and what the ground did at the last step."""

    def __init__(self, config: SimRobotConfig, slip_model: SlipModel | None = None) -> None:
        self.config = config
        self._g = config.geometry
        self._pos = wheel_positions(self._g)
        self._slip_model = slip_model if slip_model is not None else equilibrium_slip_model
        self._force_model = config.soil_model == "force" and slip_model is None
        self._slip_cache: dict[tuple[Any, float], tuple[float, float]] = {}
        self._solver: WheelSoilSolver | None = None
        self._traction_share = np.full(4, 0.25)
        self.loads_n = np.array(config.loads_n(), dtype=np.float64)
        self.tow_resistance_n = config.tow_resistance_n  # may be changed between steps (load phases)
        # the wheel-soil truth of the last step; zeros on firm ground
        self.slip: FloatArray = np.zeros(4)  # the model's slip (kinematic) or the realised one (force)
        self.sinkage_m: FloatArray = np.zeros(4)
        self.realised_slip: FloatArray = np.zeros(4)
        self.slip_angle_rad: FloatArray = np.zeros(4)
        self.torque_nm: FloatArray = np.zeros(4)
        self.stuck = (False, False, False, False)
        self.power_w = 0.0

    def rest(self, x_m: float, y_m: float, yaw_rad: float, soil_at: SoilAt | None) -> None:
        """Standing still at a pose: no slip, torque or power; each wheel's sinkage of its soil (stuck is kept)."""
        self.slip, self.sinkage_m = self._soil(x_m, y_m, yaw_rad, soil_at, np.zeros(4))
        self.realised_slip = np.zeros(4)
        self.slip_angle_rad = np.zeros(4)
        self.torque_nm = np.zeros(4)
        self.power_w = 0.0

    def drive(self, x_m: float, y_m: float, yaw_rad: float, angles_rad: FloatArray, rim_mps: FloatArray,
              twist: Twist, dt_s: float, soil_at: SoilAt | None) -> Twist:
        """The body twist over a step at these rim speeds and wheel angles, from the last step's ``twist``."""
        soils = self._soils_under(x_m, y_m, yaw_rad, soil_at)
        if soils is None:
            vx, vy, wz = fit_twist(angles_rad, rim_mps, self._g)  # firm ground: the command exactly
            self.slip = self.sinkage_m = np.zeros(4)
            self.realised_slip, self.slip_angle_rad, self.torque_nm, self.power_w = \
                np.zeros(4), np.zeros(4), np.zeros(4), 0.0
            self.stuck = (False, False, False, False)
        elif self._force_model:
            sol = self._force_solver().solve(soils, rim_mps, angles_rad, twist, dt_s, self._external(twist))
            vx, vy, wz = sol.twist
            self.slip, self.sinkage_m = sol.slip, sol.sinkage_m
            self.realised_slip, self.slip_angle_rad, self.torque_nm = sol.slip.copy(), sol.slip_angle_rad, sol.torque_nm
            self.stuck = (bool(sol.stuck[0]), bool(sol.stuck[1]), bool(sol.stuck[2]), bool(sol.stuck[3]))
            self.power_w = float(np.sum(sol.torque_nm * rim_mps)) / self._g.wheel_radius_m
        else:
            self.slip, self.sinkage_m = self._soil(x_m, y_m, yaw_rad, soil_at, rim_mps)
            ground = rim_mps * (1.0 - self.slip)
            vx, vy, wz = fit_twist(angles_rad, ground, self._g)
            self.realised_slip = self._realised(angles_rad, rim_mps, (vx, vy, wz))
            self.stuck = (False, False, False, False)
        return vx, vy, wz

    def traction(self, rim_mps: FloatArray, dt_s: float) -> FloatArray:
        """The rim speeds the traction controller sends (unchanged with ``traction="none"`` or no slip yet).

        Slip-aware: the slipping wheels slowed, the others sped up, the sum of speeds kept.  The wanted
        shares come from :func:`~vinerow.terramechanics.traction.redistribute_by_slip` on the last step's
        slips with the target ``max(traction_target_slip, least slip + 0.1)`` (on soft soil every wheel
        slips more than a firm-ground target), floored at 0.1 (a wheel with no speed only drags) and
        followed with a 0.5 s first-order lag (no chatter against the slip it causes).
        """
        if self.config.traction != "redistribute" or not np.any(self.slip > 0.0):
            return rim_mps
        from vinerow.terramechanics.traction import redistribute_by_slip

        total = float(np.sum(np.abs(rim_mps)))
        if total <= 0.0:
            return rim_mps
        cfg = self.config
        target = min(0.95, max(cfg.traction_target_slip, float(np.min(self.slip)) + 0.1))
        wanted = np.maximum(redistribute_by_slip(1.0, self.slip, target_slip=target,
                                                 softness=cfg.traction_softness), 0.1)
        wanted = wanted / float(np.sum(wanted))
        self._traction_share += min(1.0, dt_s / 0.5) * (wanted - self._traction_share)
        weights = np.abs(rim_mps) / total * self._traction_share * 4.0
        weights = weights / max(float(np.sum(weights)), 1e-12)
        out: FloatArray = np.sign(rim_mps) * weights * total
        return out

    # -------------------------------------------------------------- helpers
    def _soils_under(self, x_m: float, y_m: float, yaw_rad: float, soil_at: SoilAt | None) -> list[Soil | None] | None:
        if soil_at is None:
            return None
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        soils = [soil_at(x_m + c * px - s * py, y_m + s * px + c * py) for px, py in self._pos]
        return None if all(x is None for x in soils) else soils

    def _force_solver(self) -> WheelSoilSolver:
        if self._solver is None:
            from vinerow.sim.wheel_soil import WheelSoilSolver

            g = self._g
            inertia = self.config.yaw_inertia_kg_m2
            if inertia <= 0.0:
                length, width = g.wheelbase_m + 2.0 * g.wheel_radius_m, g.track_m + g.wheel_width_m
                inertia = g.mass_kg * (length**2 + width**2) / 12.0
            self._solver = WheelSoilSolver(g.wheel_radius_m, g.wheel_width_m, self.loads_n, self._pos, g.mass_kg,
                                           inertia)
        return self._solver

    def _external(self, twist: Twist) -> Twist:
        drag = self.tow_resistance_n
        if drag <= 0.0:
            return (0.0, 0.0, 0.0)
        scale = max(-1.0, min(1.0, twist[0] / 0.02))  # fades in like the wheel forces: nothing at rest
        return (-drag * scale, 0.0, 0.0)

    def _realised(self, angles_rad: FloatArray, rim_mps: FloatArray, twist: Twist) -> FloatArray:
        from vinerow.sim.wheel_soil import realised_slip

        return realised_slip(rim_mps, angles_rad, self._pos, twist)

    def _soil(self, x_m: float, y_m: float, yaw_rad: float, soil_at: SoilAt | None,
              rim_mps: FloatArray) -> tuple[FloatArray, FloatArray]:
        slip = np.zeros(4)
        sink = np.zeros(4)
        if soil_at is None:
            return slip, sink
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        for i, (px, py) in enumerate(self._pos):
            soil = soil_at(x_m + c * px - s * py, y_m + s * px + c * py)
            if soil is None:
                continue
            wheel_slip, wheel_sink = self._slip_of(soil, float(self.loads_n[i]))
            slip[i] = wheel_slip if rim_mps[i] != 0.0 else 0.0
            sink[i] = wheel_sink
        return slip, sink

    def _slip_of(self, soil: Soil, load_n: float) -> tuple[float, float]:
        try:
            key: tuple[Any, float] = (soil, round(load_n, 6))
            hash(key)
        except TypeError:
            key = (id(soil), round(load_n, 6))
        hit = self._slip_cache.get(key)
        if hit is not None:
            return hit
        try:
            slip, sink = self._slip_model(soil, self._g.wheel_radius_m, self._g.wheel_width_m, load_n)
        except SoilError:
            # the soil cannot carry the wheel: it sinks to the axle and spins in place (stuck)
            slip, sink = 1.0, self._g.wheel_radius_m
        except ConfigError as exc:
            raise SimulationError(f"wheel-soil model failed: {exc}") from exc
        if not (math.isfinite(slip) and math.isfinite(sink)):
            raise SimulationError(f"wheel-soil model returned non-finite slip/sinkage ({slip}, {sink})")
        value = (min(1.0, max(0.0, slip)), max(0.0, sink))
        if len(self._slip_cache) >= self.config.slip_cache_size:
            self._slip_cache.clear()
        if self.config.slip_cache_size > 0:
            self._slip_cache[key] = value
        return value
