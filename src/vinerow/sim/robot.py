"""The simulated thesis robot: 4WS kinematics, mode changes, speed limits, wheel slip and encoders.

Each :meth:`SimRobot.step` takes the arbiter's :class:`~vinerow.records.DriveCommand`
and a time step and returns the new :class:`RobotState` (ground truth):

1. Mode change: when the commanded mode differs from the robot's, the robot
   first brakes to zero at ``max_accel_mps2`` in its old mode, then turns its
   wheels from their angles to the new mode's over ``mode_change_s``
   (linearly); it does not move meanwhile.  Commands arriving during a
   change wait for it to finish.
2. In a mode, the speed follows the command limited by ``max_accel_mps2``
   and the steering angle (2wd/4wd: the inner front wheel, the others set by
   the Ackermann linkage) moves towards the command at ``steer_rate_radps``.
3. The motor controller spins each wheel at the rim speed that realises the
   command exactly at the steering angle reached
   (:func:`vinerow.vehicle.kinematics.wheel_commands`, at the step's mean speed).
   On firm ground the body moves with that twist.  On soil (``soil_at``
   gives a ``Soil`` under a wheel) the default ``soil_model="force"`` solves
   the body twist where the four wheels' Wong-Reece forces (drawbar pull,
   lateral shear and bulldozing, at each wheel's *realised* slip and slip
   angle) balance the body's inertia (:mod:`vinerow.sim.wheel_soil`): each
   wheel's ``wheel_slip`` is then ``1 - v_i / (r omega_i)`` of its own
   contact velocity, its torque and sinkage those of the model there.  A
   wheel on a soil that cannot carry it is sunk to the axle and held (stuck).
   ``soil_model="kinematic"`` (and any custom ``slip_model``) is the older
   model: each wheel's ground speed is ``r omega (1 - slip)`` with the
   equilibrium slip of its soil, the twist the least-squares fit of the four
   (:func:`~vinerow.vehicle.kinematics.fit_twist`); ``wheel_slip`` is that
   model slip, ``realised_slip`` what the fitted body actually does at each
   wheel.  Slips are cached per (soil, wheel load) there.
   ``traction="redistribute"`` is a traction controller on the speed-driven
   wheels: the rim speeds are re-split by the previous step's slips
   (:func:`vinerow.terramechanics.traction.redistribute_by_slip` applied to
   speeds, their sum kept, see :meth:`SimRobot._traction`), so a wheel
   slipping well above the others is slowed and the others speed up.
4. The pose integrates that twist exactly (circular arc over the step).
5. Encoders count ``ticks_per_turn`` per wheel revolution, up when the wheel
   rolls forward, floored to whole ticks (quantisation), optionally with a
   Gaussian read jitter ``encoder_noise_ticks`` (not accumulated), and wrap
   around as signed ``counter_bits``-bit counters.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from vinerow.config import RobotGeometry
from vinerow.errors import ConfigError, SimulationError, SoilError
from vinerow.estimation.odometry import EncoderReading
from vinerow.records import DriveCommand, Pose2D, SteeringMode
from vinerow.vehicle.kinematics import (
    clip_steer,
    fit_twist,
    steer_limit_rad,
    wheel_angles,
    wheel_commands,
    wheel_positions,
)

if TYPE_CHECKING:
    from vinerow.terramechanics.soils import Soil

FloatArray = NDArray[np.float64]
GRAVITY_M_S2 = 9.80665
_ORIGIN = Pose2D()
_STEERED = (SteeringMode.TWO_WD, SteeringMode.FOUR_WD)

# (soil, wheel radius m, wheel width m, wheel load N) -> (slip in [0, 1], sinkage m)
SlipModel = Callable[["Soil", float, float, float], tuple[float, float]]
SoilAt = Callable[[float, float], "Soil | None"]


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


def _toward(value: float, target: float, step: float) -> float:
    if abs(target - value) <= step:
        return target
    return value + math.copysign(step, target - value)


def _wrap_counter(value: int, bits: int) -> int:
    span = 1 << bits
    return ((value + span // 2) % span) - span // 2


def _default_slip_model() -> SlipModel:
    for name in ("vinerow.terramechanics", "vinerow.terramechanics.wheel", "vinerow.terramechanics.estimate"):
        try:
            module = importlib.import_module(name)
        except ImportError:
            continue
        fn = getattr(module, "equilibrium_slip", None)
        if fn is not None:
            def model(soil: Soil, radius_m: float, width_m: float, load_n: float, _fn: Any = fn) -> tuple[float, float]:
                slip, sinkage = _fn(soil, radius_m, width_m, load_n)
                return float(slip), float(sinkage)

            return model
    raise SimulationError("a soil was given but vinerow.terramechanics has no equilibrium_slip (yet)")


class SimRobot:
    """The simulated thesis robot (ground truth). Deterministic for a given ``rng``."""

    def __init__(
        self,
        config: SimRobotConfig = SimRobotConfig(),
        start: Pose2D = _ORIGIN,
        rng: np.random.Generator | None = None,
        slip_model: SlipModel | None = None,
    ) -> None:
        self.config = config
        self._g = config.geometry
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._slip_model = slip_model
        self._force_model = config.soil_model == "force" and slip_model is None
        self._slip_cache: dict[tuple[Any, float], tuple[float, float]] = {}
        self._pos = wheel_positions(self._g)
        self._ticks_per_m = self._g.ticks_per_turn / (2.0 * math.pi * self._g.wheel_radius_m)
        self._t = 0.0
        self._x, self._y, self._th = start.x_m, start.y_m, start.yaw_rad
        self._mode = SteeringMode.TWO_WD
        self._speed = 0.0
        self._steer = 0.0  # steering angle reached (inner front wheel), moves at steer_rate
        self._steer_cmd = 0.0
        self._angles = np.zeros(4)
        self._transition: tuple[SteeringMode, FloatArray, FloatArray, float] | None = None  # target, from, to, t
        self._ticks_f = np.zeros(4)
        self._twist = (0.0, 0.0, 0.0)
        self._spin = np.zeros(4)
        self._slip = np.zeros(4)
        self._sink = np.zeros(4)
        self._real_slip = np.zeros(4)
        self._beta = np.zeros(4)
        self._torque = np.zeros(4)
        self._stuck = (False, False, False, False)
        self._power = 0.0
        self._energy = 0.0
        self._loads = np.array(config.loads_n(), dtype=np.float64)
        self.tow_resistance_n = config.tow_resistance_n  # may be changed between steps (load phases)
        self._solver: Any = None
        self._traction_share = np.full(4, 0.25)
        self._state = self._make_state()

    @property
    def state(self) -> RobotState:
        return self._state

    def encoder_reading(self, measured_steer: bool = True) -> EncoderReading:
        """The current counters as an odometry reading, with the mode and the thesis steering word W.

        With ``measured_steer`` W comes from the actual inner front wheel angle
        (a robot with steering-angle feedback); otherwise it is the command,
        as the thesis logs it, which runs ahead of the wheels while they turn.
        """
        s = self._state
        if s.mode not in _STEERED:
            return EncoderReading(s.stamp_s, s.encoder_ticks, s.mode, -1.0)  # B.5: side and circ send W = -1
        lock = steer_limit_rad(self._g)
        word = (s.steer_rad if measured_steer else self._steer_cmd) / lock
        return EncoderReading(s.stamp_s, s.encoder_ticks, s.mode, word)

    # ------------------------------------------------------------------ step
    def step(self, drive: DriveCommand, dt_s: float, soil_at: SoilAt | None = None) -> RobotState:
        if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and dt_s > 0):
            raise SimulationError(f"dt_s must be a positive number, got {dt_s!r}")
        if not isinstance(drive.mode, SteeringMode):
            raise SimulationError(f"DriveCommand.mode must be a SteeringMode, got {drive.mode!r}")
        if not (math.isfinite(drive.speed_mps) and math.isfinite(drive.steer_rad)):
            raise SimulationError(f"DriveCommand speed and steering must be finite, got {drive!r}")
        cfg = self.config
        dv = cfg.max_accel_mps2 * dt_s
        v0 = self._speed
        self._t += dt_s

        if self._transition is not None:
            self._advance_transition(dt_s)
            self._no_motion(soil_at)
            self._state = self._make_state()
            return self._state

        if drive.mode is not self._mode:
            if v0 == 0.0:
                target_angles = wheel_angles(drive.mode, 0.0, self._g)
                self._transition = (drive.mode, self._angles.copy(), target_angles, 0.0)
                self._steer = self._steer_cmd = 0.0
                self._advance_transition(dt_s)
                self._no_motion(soil_at)
                self._state = self._make_state()
                return self._state
            v1 = _toward(v0, 0.0, dv)  # brake in the old mode before turning the wheels
        else:
            target = 0.0 if drive.transitioning else drive.speed_mps
            v1 = _toward(v0, target, dv)
            # one steering linkage: the Ackermann angle moves at steer_rate, all wheels follow it
            self._steer_cmd = clip_steer(drive.steer_rad, self._g) if self._mode in _STEERED else 0.0
            self._steer = _toward(self._steer, self._steer_cmd, cfg.steer_rate_radps * dt_s)
            self._angles = wheel_angles(self._mode, self._steer, self._g)
        self._speed = v1
        self._move(0.5 * (v0 + v1), dt_s, soil_at)
        self._state = self._make_state()
        return self._state

    # -------------------------------------------------------------- helpers
    def _advance_transition(self, dt_s: float) -> None:
        assert self._transition is not None
        target, start, end, elapsed = self._transition
        elapsed += dt_s
        total = self.config.mode_change_s
        frac = 1.0 if total <= 0 or elapsed >= total - 1e-9 else elapsed / total
        self._angles = start + (end - start) * frac
        if frac >= 1.0:
            self._mode = target
            self._angles = end.copy()
            self._transition = None
        else:
            self._transition = (target, start, end, elapsed)

    def _no_motion(self, soil_at: SoilAt | None) -> None:
        self._speed = 0.0
        self._twist = (0.0, 0.0, 0.0)
        self._spin = np.zeros(4)
        self._slip, self._sink = self._soil(soil_at, np.zeros(4))
        self._real_slip = np.zeros(4)
        self._beta = np.zeros(4)
        self._torque = np.zeros(4)
        self._power = 0.0

    def _move(self, speed_mps: float, dt_s: float, soil_at: SoilAt | None) -> None:
        _, rim = wheel_commands(DriveCommand(self._mode, speed_mps, self._steer), self._g)
        if self.config.traction == "redistribute" and np.any(self._slip > 0.0):
            rim = self._traction(rim, dt_s)
        soils = self._soils_under(soil_at)
        if soils is None:
            vx, vy, wz = fit_twist(self._angles, rim, self._g)  # firm ground: the command exactly
            slip = sink = np.zeros(4)
            self._real_slip, self._beta, self._torque, self._power = np.zeros(4), np.zeros(4), np.zeros(4), 0.0
            self._stuck = (False, False, False, False)
        elif self._force_model:
            sol = self._force_solver().solve(soils, rim, self._angles, self._twist, dt_s, self._external())
            vx, vy, wz = sol.twist
            slip, sink = sol.slip, sol.sinkage_m
            self._real_slip, self._beta, self._torque = sol.slip.copy(), sol.slip_angle_rad, sol.torque_nm
            self._stuck = (bool(sol.stuck[0]), bool(sol.stuck[1]), bool(sol.stuck[2]), bool(sol.stuck[3]))
            self._power = float(np.sum(sol.torque_nm * rim)) / self._g.wheel_radius_m
        else:
            slip, sink = self._soil(soil_at, rim)
            ground = rim * (1.0 - slip)
            vx, vy, wz = fit_twist(self._angles, ground, self._g)
            self._real_slip = self._realised(rim, (vx, vy, wz))
            self._stuck = (False, False, False, False)
        self._energy += self._power * dt_s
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
        self._ticks_f += rim * dt_s * self._ticks_per_m
        self._slip, self._sink = slip, sink

    def _traction(self, rim: FloatArray, dt_s: float) -> FloatArray:
        """Slip-aware rim speeds: the slipping wheels slowed, the others sped up, the sum of speeds kept.

        The wanted shares come from :func:`~vinerow.terramechanics.traction.redistribute_by_slip` on
        the last step's slips with the target ``max(traction_target_slip, least slip + 0.1)`` (on soft
        soil every wheel slips more than a firm-ground target), floored at 0.1 (a wheel with no speed
        only drags) and followed with a 0.5 s first-order lag (no chatter against the slip it causes).
        """
        from vinerow.terramechanics.traction import redistribute_by_slip

        total = float(np.sum(np.abs(rim)))
        if total <= 0.0:
            return rim
        cfg = self.config
        target = min(0.95, max(cfg.traction_target_slip, float(np.min(self._slip)) + 0.1))
        wanted = np.maximum(redistribute_by_slip(1.0, self._slip, target_slip=target,
                                                 softness=cfg.traction_softness), 0.1)
        wanted = wanted / float(np.sum(wanted))
        self._traction_share += min(1.0, dt_s / 0.5) * (wanted - self._traction_share)
        weights = np.abs(rim) / total * self._traction_share * 4.0
        weights = weights / max(float(np.sum(weights)), 1e-12)
        out: FloatArray = np.sign(rim) * weights * total
        return out

    def _soils_under(self, soil_at: SoilAt | None) -> list[Soil | None] | None:
        if soil_at is None:
            return None
        c, s = math.cos(self._th), math.sin(self._th)
        soils = [soil_at(self._x + c * px - s * py, self._y + s * px + c * py) for px, py in self._pos]
        return None if all(x is None for x in soils) else soils

    def _force_solver(self) -> Any:
        if self._solver is None:
            from vinerow.sim.wheel_soil import WheelSoilSolver

            g = self._g
            inertia = self.config.yaw_inertia_kg_m2
            if inertia <= 0.0:
                length, width = g.wheelbase_m + 2.0 * g.wheel_radius_m, g.track_m + g.wheel_width_m
                inertia = g.mass_kg * (length**2 + width**2) / 12.0
            self._solver = WheelSoilSolver(g.wheel_radius_m, g.wheel_width_m, self._loads, self._pos, g.mass_kg,
                                           inertia)
        return self._solver

    def _external(self) -> tuple[float, float, float]:
        drag = self.tow_resistance_n
        if drag <= 0.0:
            return (0.0, 0.0, 0.0)
        vx = self._twist[0]
        scale = max(-1.0, min(1.0, vx / 0.02))  # fades in like the wheel forces: nothing at rest
        return (-drag * scale, 0.0, 0.0)

    def _realised(self, rim: FloatArray, twist: tuple[float, float, float]) -> FloatArray:
        from vinerow.sim.wheel_soil import realised_slip

        return realised_slip(rim, self._angles, self._pos, twist)

    def _soil(self, soil_at: SoilAt | None, rim: FloatArray) -> tuple[FloatArray, FloatArray]:
        slip = np.zeros(4)
        sink = np.zeros(4)
        if soil_at is None:
            return slip, sink
        c, s = math.cos(self._th), math.sin(self._th)
        for i, (px, py) in enumerate(self._pos):
            soil = soil_at(self._x + c * px - s * py, self._y + s * px + c * py)
            if soil is None:
                continue
            wheel_slip, wheel_sink = self._slip_of(soil, float(self._loads[i]))
            slip[i] = wheel_slip if rim[i] != 0.0 else 0.0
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
        if self._slip_model is None:
            self._slip_model = _default_slip_model()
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

    def _counts(self) -> tuple[int, int, int, int]:
        cfg = self.config
        raw = self._ticks_f
        if cfg.encoder_noise_ticks > 0:
            raw = raw + self._rng.normal(0.0, cfg.encoder_noise_ticks, 4)
        starts = cfg.encoder_start_ticks
        out = [_wrap_counter(math.floor(float(r)) + int(s), cfg.counter_bits) for r, s in zip(raw, starts, strict=True)]
        return (out[0], out[1], out[2], out[3])

    def _make_state(self) -> RobotState:
        mode = self._transition[0] if self._transition is not None else self._mode
        return RobotState(
            stamp_s=self._t,
            pose=Pose2D(self._x, self._y, self._th),
            vx_mps=self._twist[0],
            vy_mps=self._twist[1],
            wz_radps=self._twist[2],
            mode=mode,
            transitioning=self._transition is not None,
            wheel_angles_rad=self._angles.copy(),
            wheel_speeds_radps=self._spin.copy(),
            encoder_ticks=self._counts(),
            wheel_slip=self._slip.copy(),
            sinkage_m=self._sink.copy(),
            speed_mps=self._speed,
            steer_rad=self._steer,
            realised_slip=self._real_slip.copy(),
            slip_angle_rad=np.array(self._beta, dtype=np.float64),
            wheel_torque_nm=np.array(self._torque, dtype=np.float64),
            wheel_loads_n=self._loads.copy(),
            stuck=self._stuck,
            drive_power_w=self._power,
            energy_j=self._energy,
        )
