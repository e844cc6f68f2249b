"""The simulated thesis robot: 4WS kinematics, mode changes, speed limits, wheel slip and encoders.

Each :meth:`SimRobot.step` takes the arbiter's :class:`~vinerow.records.DriveCommand`
and a time step and returns the new :class:`RobotState` (ground truth).
:class:`SimRobot` composes three parts, each in its own module:

* the steering (:class:`~vinerow.sim.steering.SteeringMechanism`): when the
  commanded mode differs from the robot's, the robot first brakes to zero at
  ``max_accel_mps2`` in its old mode, then turns its wheels from their angles
  to the new mode's over ``mode_change_s`` (linearly); it does not move
  meanwhile.  Commands arriving during a change wait for it to finish.  In a
  mode the speed follows the command limited by ``max_accel_mps2`` and the
  steering angle (2wd/4wd: the inner front wheel, the others set by the
  Ackermann linkage) moves towards the command at ``steer_rate_radps``;
* the wheel-soil contact (:class:`~vinerow.sim.contact.WheelSoilContact`):
  the motor controller spins each wheel at the rim speed that realises the
  command exactly at the steering angle reached
  (:func:`vinerow.vehicle.kinematics.wheel_commands`, at the step's mean
  speed; re-split by the traction controller with
  ``traction="redistribute"``); the contact turns the rim speeds into the
  body twist, on firm ground exactly, on soil by the force balance
  (``soil_model="force"``) or the equilibrium slip (``"kinematic"``, or a
  custom ``slip_model``);
* the encoders (:class:`~vinerow.sim.encoders.WheelEncoders`): ``ticks_per_turn``
  per wheel revolution, floored to whole ticks, an optional Gaussian read
  jitter ``encoder_noise_ticks``, signed ``counter_bits``-bit counters.

The pose integrates the twist exactly (circular arc over the step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vinerow.config import RobotGeometry
from vinerow.errors import ConfigError, SimulationError
from vinerow.estimation.odometry import EncoderReading
from vinerow.records import DriveCommand, FloatArray, Pose2D, SteeringMode
from vinerow.sim.contact import SlipModel, SoilAt, WheelSoilContact
from vinerow.sim.encoders import WheelEncoders
from vinerow.sim.steering import SteeringMechanism, toward
from vinerow.vehicle.kinematics import wheel_commands

__all__ = ["GRAVITY_M_S2", "RobotState", "SimRobot", "SimRobotConfig", "SlipModel", "SoilAt"]

GRAVITY_M_S2 = 9.80665
_ORIGIN = Pose2D()


@dataclass(frozen=True)
class SimRobotConfig:
    geometry: RobotGeometry = field(default_factory=RobotGeometry)
    mode_change_s: float = 5.0  # B.5 securetime: the wheels need it to turn into a new mode
    max_accel_mps2: float = 0.5  # B.5 ramp: 0.05 of V per 0.1 s tick, V = 1 taken as 1 m/s
    steer_rate_radps: float = math.radians(60.0)  # assumed: 30 deg lock reached in 0.5 s
    encoder_noise_ticks: float = 0.0  # std of a Gaussian read jitter on each count (0: quantisation only)
    encoder_start_ticks: tuple[int, int, int, int] = (0, 0, 0, 0)  # RL, RR, FR, FL counter values at start
    counter_bits: int = 32  # the counters wrap as signed int32 like the real ones
    slip_cache_size: int = 4096  # entries of the (soil, load) -> (slip, sinkage) cache
    soil_model: str = "force"  # "force": twist from the wheel-soil force balance; "kinematic": r omega (1 - s)
    wheel_loads_n: tuple[float, float, float, float] | None = None  # RL, RR, FR, FL; None: m g / 4 each
    yaw_inertia_kg_m2: float = 0.0  # 0: a uniform box of wheelbase + 2 r by track + b
    tow_resistance_n: float = 0.0  # a towed implement's drag along -x while moving forward (N)
    traction: str = "none"  # "none" | "redistribute" (slip-aware rim speeds)
    traction_target_slip: float = 0.2
    traction_softness: float = 0.05

    def __post_init__(self) -> None:
        for name in ("mode_change_s", "encoder_noise_ticks"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"SimRobotConfig.{name} must be >= 0, got {value!r}")
        for name in ("max_accel_mps2", "steer_rate_radps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"SimRobotConfig.{name} must be > 0, got {value!r}")
        if len(self.encoder_start_ticks) != 4:
            raise ConfigError("SimRobotConfig.encoder_start_ticks needs four counters (RL, RR, FR, FL)")
        if self.counter_bits not in (16, 24, 32, 64):
            raise ConfigError(f"SimRobotConfig.counter_bits must be 16, 24, 32 or 64, got {self.counter_bits!r}")
        if self.slip_cache_size < 0:
            raise ConfigError("SimRobotConfig.slip_cache_size must be >= 0")
        if self.soil_model not in ("force", "kinematic"):
            raise ConfigError(f"SimRobotConfig.soil_model must be 'force' or 'kinematic', got {self.soil_model!r}")
        if self.traction not in ("none", "redistribute"):
            raise ConfigError(f"SimRobotConfig.traction must be 'none' or 'redistribute', got {self.traction!r}")
        if self.wheel_loads_n is not None and (
            len(self.wheel_loads_n) != 4 or not all(math.isfinite(w) and w > 0 for w in self.wheel_loads_n)
        ):
            raise ConfigError(f"SimRobotConfig.wheel_loads_n needs four positive loads, got {self.wheel_loads_n!r}")
        for name in ("yaw_inertia_kg_m2", "tow_resistance_n"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"SimRobotConfig.{name} must be >= 0, got {value!r}")
        if not (0.0 < self.traction_target_slip < 1.0 and self.traction_softness > 0.0):
            raise ConfigError("SimRobotConfig.traction_target_slip must be in (0, 1) and traction_softness > 0")

    def loads_n(self) -> tuple[float, float, float, float]:
        """Static wheel loads RL, RR, FR, FL."""
        if self.wheel_loads_n is not None:
            return self.wheel_loads_n
        w = self.geometry.mass_kg * GRAVITY_M_S2 / 4.0
        return (w, w, w, w)


@dataclass(frozen=True)
class RobotState:
    """Ground truth after a step. Wheel arrays are in the order RL, RR, FR, FL."""

    stamp_s: float
    pose: Pose2D  # world frame
    vx_mps: float  # body frame (base_link) twist over the last step
    vy_mps: float
    wz_radps: float
    mode: SteeringMode  # the mode the wheels are in, or turning into while transitioning
    transitioning: bool
    wheel_angles_rad: FloatArray  # (4,)
    wheel_speeds_radps: FloatArray  # (4,) wheel spin, positive rolling forward
    encoder_ticks: tuple[int, int, int, int]
    wheel_slip: FloatArray  # (4,) 0 = pure rolling, 1 = spinning in place
    sinkage_m: FloatArray  # (4,)
    speed_mps: float = 0.0  # the drive speed (DriveCommand.speed_mps units) reached
    steer_rad: float = 0.0  # steering angle reached (2wd / 4wd, inner front wheel; the command runs ahead)
    # wheel-soil truth (order RL, RR, FR, FL); zeros on firm ground
    realised_slip: FloatArray = field(default_factory=lambda: np.zeros(4))  # 1 - v_i/(r omega_i), contact velocity
    slip_angle_rad: FloatArray = field(default_factory=lambda: np.zeros(4))
    wheel_torque_nm: FloatArray = field(default_factory=lambda: np.zeros(4))  # motor torque = soil resistance
    wheel_loads_n: FloatArray = field(default_factory=lambda: np.zeros(4))
    stuck: tuple[bool, bool, bool, bool] = (False, False, False, False)  # the soil cannot carry the wheel
    drive_power_w: float = 0.0  # sum of torque x wheel spin over the last step
    energy_j: float = 0.0  # drive energy since the start

    @property
    def settled_mode(self) -> SteeringMode | None:
        """Wheel feedback for the arbiter: the mode reached, or None while turning."""
        return None if self.transitioning else self.mode


class SimRobot:
    """The simulated thesis robot (ground truth). Deterministic for a given ``rng`` (the encoders' read jitter)."""

    def __init__(
        self,
        config: SimRobotConfig = SimRobotConfig(),
        start: Pose2D = _ORIGIN,
        rng: np.random.Generator | None = None,
        slip_model: SlipModel | None = None,
    ) -> None:
        self.config = config
        self._g = config.geometry
        self.steering = SteeringMechanism(self._g, config.mode_change_s, config.steer_rate_radps)
        self.contact = WheelSoilContact(config, slip_model)
        self.encoders = WheelEncoders(self._g, config.encoder_start_ticks, config.counter_bits,
                                      config.encoder_noise_ticks, rng if rng is not None else np.random.default_rng(0))
        self._t = 0.0
        self._x, self._y, self._th = start.x_m, start.y_m, start.yaw_rad
        self._speed = 0.0
        self._twist = (0.0, 0.0, 0.0)
        self._spin = np.zeros(4)
        self._energy = 0.0
        self._state = self._make_state()

    @property
    def state(self) -> RobotState:
        return self._state

    @property
    def tow_resistance_n(self) -> float:
        """A towed implement's drag (N) along -x while moving forward; may be changed between steps."""
        return self.contact.tow_resistance_n

    @tow_resistance_n.setter
    def tow_resistance_n(self, value: float) -> None:
        self.contact.tow_resistance_n = value

    def encoder_reading(self, measured_steer: bool = True) -> EncoderReading:
        """The current counters as an odometry reading, with the mode and the thesis steering word W.

        With ``measured_steer`` W comes from the actual inner front wheel angle
        (a robot with steering-angle feedback); otherwise it is the command,
        as the thesis logs it, which runs ahead of the wheels while they turn.
        Side and circ send W = -1 (B.5).
        """
        s = self._state
        return EncoderReading(s.stamp_s, s.encoder_ticks, s.mode, self.steering.steering_word(measured_steer))

    def step(self, drive: DriveCommand, dt_s: float, soil_at: SoilAt | None = None) -> RobotState:
        """Advance by ``dt_s`` under ``drive``; ``soil_at(x, y)`` is the soil under a world point (None: firm)."""
        if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and dt_s > 0):
            raise SimulationError(f"dt_s must be a positive number, got {dt_s!r}")
        if not isinstance(drive.mode, SteeringMode):
            raise SimulationError(f"DriveCommand.mode must be a SteeringMode, got {drive.mode!r}")
        if not (math.isfinite(drive.speed_mps) and math.isfinite(drive.steer_rad)):
            raise SimulationError(f"DriveCommand speed and steering must be finite, got {drive!r}")
        steering = self.steering
        dv = self.config.max_accel_mps2 * dt_s
        v0 = self._speed
        self._t += dt_s
        if steering.changing or (drive.mode is not steering.mode and v0 == 0.0):
            if steering.changing:
                steering.advance_change(dt_s)
            else:
                steering.start_change(drive.mode, dt_s)
            self._rest(soil_at)
        else:
            if drive.mode is not steering.mode:
                v1 = toward(v0, 0.0, dv)  # brake in the old mode before turning the wheels
            else:
                v1 = toward(v0, 0.0 if drive.transitioning else drive.speed_mps, dv)
                steering.steer(drive.steer_rad, dt_s)
            self._speed = v1
            self._move(0.5 * (v0 + v1), dt_s, soil_at)
        self._state = self._make_state()
        return self._state

    # -------------------------------------------------------------- helpers
    def _rest(self, soil_at: SoilAt | None) -> None:
        self._speed = 0.0
        self._twist = (0.0, 0.0, 0.0)
        self._spin = np.zeros(4)
        self.contact.rest(self._x, self._y, self._th, soil_at)

    def _move(self, speed_mps: float, dt_s: float, soil_at: SoilAt | None) -> None:
        steering = self.steering
        _, rim = wheel_commands(DriveCommand(steering.mode, speed_mps, steering.steer_rad), self._g)
        rim = self.contact.traction(rim, dt_s)
        vx, vy, wz = self.contact.drive(self._x, self._y, self._th, steering.angles_rad, rim, self._twist, dt_s,
                                        soil_at)
        self._energy += self.contact.power_w * dt_s
        # exact arc for a constant twist over the step
        dth = wz * dt_s
        tx, ty = vx * dt_s, vy * dt_s
        if abs(dth) < 1e-9:
            c1, c2 = 1.0 - dth * dth / 6.0, dth / 2.0
        else:
            c1, c2 = math.sin(dth) / dth, (1.0 - math.cos(dth)) / dth
        bx, by = c1 * tx - c2 * ty, c2 * tx + c1 * ty
        c, s = math.cos(self._th), math.sin(self._th)
        self._x += c * bx - s * by
        self._y += s * bx + c * by
        self._th = math.atan2(math.sin(self._th + dth), math.cos(self._th + dth))
        self._twist = (vx, vy, wz)
        self._spin = rim / self._g.wheel_radius_m
        self.encoders.advance(rim, dt_s)

    def _make_state(self) -> RobotState:
        contact = self.contact
        return RobotState(
            stamp_s=self._t,
            pose=Pose2D(self._x, self._y, self._th),
            vx_mps=self._twist[0],
            vy_mps=self._twist[1],
            wz_radps=self._twist[2],
            mode=self.steering.reported_mode,
            transitioning=self.steering.changing,
            wheel_angles_rad=self.steering.angles_rad.copy(),
            wheel_speeds_radps=self._spin.copy(),
            encoder_ticks=self.encoders.counts(),
            wheel_slip=contact.slip.copy(),
            sinkage_m=contact.sinkage_m.copy(),
            speed_mps=self._speed,
            steer_rad=self.steering.steer_rad,
            realised_slip=contact.realised_slip.copy(),
            slip_angle_rad=np.array(contact.slip_angle_rad, dtype=np.float64),
            wheel_torque_nm=np.array(contact.torque_nm, dtype=np.float64),
            wheel_loads_n=contact.loads_n.copy(),
            stuck=contact.stuck,
            drive_power_w=contact.power_w,
            energy_j=self._energy,
        )
