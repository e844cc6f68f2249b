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
   (:func:`vinerow.vehicle.kinematics.wheel_commands`, at the step's mean speed).  On soil, each wheel's ground speed is
   ``r omega (1 - slip)`` with the slip of the wheel-soil model at that
   wheel's position; the body twist is the least-squares fit of the four
   wheel ground velocities along their *actual* angles
   (:func:`~vinerow.vehicle.kinematics.fit_twist`), so unequal slip or wheels
   still steering make the robot drift as a real one does.  A soil that
   cannot carry the wheel (``SoilError``) leaves it stuck: slip 1, sunk to
   the axle.  Slips are cached per (soil, wheel load).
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

    def _move(self, speed_mps: float, dt_s: float, soil_at: SoilAt | None) -> None:
        _, rim = wheel_commands(DriveCommand(self._mode, speed_mps, self._steer), self._g)
        slip, sink = self._soil(soil_at, rim)
        ground = rim * (1.0 - slip)
        vx, vy, wz = fit_twist(self._angles, ground, self._g)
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

    def _soil(self, soil_at: SoilAt | None, rim: FloatArray) -> tuple[FloatArray, FloatArray]:
        slip = np.zeros(4)
        sink = np.zeros(4)
        if soil_at is None:
            return slip, sink
        c, s = math.cos(self._th), math.sin(self._th)
        load = self._g.mass_kg * GRAVITY_M_S2 / 4.0
        for i, (px, py) in enumerate(self._pos):
            soil = soil_at(self._x + c * px - s * py, self._y + s * px + c * py)
            if soil is None:
                continue
            wheel_slip, wheel_sink = self._slip_of(soil, load)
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
        )
