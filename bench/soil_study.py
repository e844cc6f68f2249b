"""Soft-soil experiments of issue 6 on the simulated robot (docs/soft-soil.md; bench/soft_soil.py prints them).

An experiment harness, not part of the package: ``bench/soft_soil.py`` (run from the repository root, this
folder on ``sys.path``) and ``tests/sim`` (``tests/sim/conftest.py`` loads it as ``soil_study``) import it.

* :func:`run_soil_case`: one closed-loop run (camera, pipeline, arbiter,
  :class:`~vinerow.sim.robot.SimRobot` in its force-balance soil model) on a
  soft-soil world, with a chosen controller, wheel size and traction mode;
  returns the loop's metrics plus the wheel-soil ones (slip, sinkage,
  energy, time stuck, progress along the row).
* :func:`slip_estimation_run`: the robot driven by a speed profile on a soil
  world, its encoders and a simulated GPS / visual-odometry velocity fed to
  :class:`~vinerow.estimation.slip.SlipEstimator`; the estimates against the
  simulator's realised slips.
* :func:`soil_param_run`: wheel torque, sinkage and slip measured (with
  noise) while the robot accelerates, cruises and brakes with changing
  tow loads; :func:`~vinerow.estimation.soil_params.estimate_dominant_params`
  recovers the soil's n and phi.
* :func:`torque_distribution_run`: the robot's wheels torque-driven
  (:meth:`TorqueDrive.step`, the wheel spin quasi-static by
  :func:`~vinerow.terramechanics.traction.slip_at_torque`) on split soil
  with a tow load, equal torques against slip-aware distributions; mean
  slip and drive energy over the same distance.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vinerow.config import RobotGeometry
from vinerow.errors import ConfigError
from vinerow.records import DriveCommand, Pose2D, SteeringMode
from vinerow.sim.camera import CameraConfig
from vinerow.sim.robot import GRAVITY_M_S2, RobotState, SimRobot, SimRobotConfig
from vinerow.sim.world import World, WorldSpec
from vinerow.terramechanics.soils import Soil

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SoilCase:
    """One configuration of the soft-soil table."""

    label: str
    controller: str = "thesis"
    wheel_radius_m: float = 0.13  # thesis B.6
    wheel_width_m: float = 0.08  # "too small and thin" (ch. 4.2), config.RobotGeometry
    traction: str = "none"


THESIS = SoilCase("thesis robot, thesis controller")
DEFAULT_CASES = (
    THESIS,
    SoilCase("wide wheels (b 0.20 m)", wheel_width_m=0.20),
    SoilCase("wide + large wheels (r 0.20, b 0.20)", wheel_radius_m=0.20, wheel_width_m=0.20),
    SoilCase("tracking controller", controller="tracking"),
    SoilCase("traction control (slip-aware rim speeds)", traction="redistribute"),
    SoilCase("tracking + wide + large + traction", controller="tracking", wheel_radius_m=0.20, wheel_width_m=0.20,
             traction="redistribute"),
)


class _RecordingRobot(SimRobot):
    """SimRobot that keeps running sums of the wheel-soil truth for the metrics."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.samples = 0
        self.moving_samples = 0
        self.slip_sum = 0.0
        self.sinkage_max_m = 0.0
        self.stuck_s = 0.0

    def step(self, drive: DriveCommand, dt_s: float, soil_at: Any = None) -> RobotState:
        s = super().step(drive, dt_s, soil_at)
        spinning = bool(np.any(np.abs(s.wheel_speeds_radps) > 1e-6))
        if spinning:
            self.moving_samples += 1
            self.slip_sum += float(np.mean(s.wheel_slip))
            speed = math.hypot(s.vx_mps, s.vy_mps) + abs(s.wz_radps) * 0.5
            if speed < 0.01:
                self.stuck_s += dt_s
        self.sinkage_max_m = max(self.sinkage_max_m, float(np.max(s.sinkage_m)))
        self.samples += 1
        return s


def robot_config(case: SoilCase, base: SimRobotConfig | None = None) -> SimRobotConfig:
    cfg = base or SimRobotConfig()
    geometry = replace(cfg.geometry, wheel_radius_m=case.wheel_radius_m, wheel_width_m=case.wheel_width_m)
    return replace(cfg, geometry=geometry, traction=case.traction)


def run_soil_case(
    case: SoilCase,
    spec: WorldSpec,
    seed: int = 0,
    camera: CameraConfig | None = None,
    max_time_s: float = 300.0,
    filter_name: str = "thesis",
    physics_hz: float = 50.0,
) -> dict[str, Any]:
    """One closed-loop run of ``case`` on the world ``spec``; the loop's metrics plus the soil ones."""
    from vinerow.sim.loop import LoopConfig, run_closed_loop
    from vinerow.sim.scenarios import build_pipeline
    from vinerow.vehicle.arbiter import Arbiter

    world = World.from_spec(spec)
    rng = np.random.default_rng(seed)
    pipeline = build_pipeline(case.controller, filter_name, None, world, np.random.default_rng([seed, 1]))
    rcfg = robot_config(case)
    robot = _RecordingRobot(rcfg, start=world.start_pose(along_m=1.0), rng=np.random.default_rng([seed, 2]))
    # the loop's geometry gives the collision footprint: larger wheels make a larger robot
    cfg = LoopConfig(camera=camera or CameraConfig(), max_time_s=max_time_s, physics_hz=physics_hz,
                     geometry=rcfg.geometry)
    result = run_closed_loop(world, pipeline, Arbiter.autonomous(), robot, rng, cfg, clock=lambda: 0.0)
    m = dict(result.metrics)
    along = result.along_m[result.in_row] if len(result.along_m) else np.zeros(0)
    progress = float(along.max() - along.min()) if along.size else 0.0
    row_len = float(world.followed_face.s_m[-1]) - 1.0
    state = robot.state
    m.update(
        case=case.label,
        seed=seed,
        progress_m=round(progress, 3),
        completed=result.end_reason == "row_end",
        row_fraction=round(progress / row_len, 3) if row_len > 0 else 0.0,
        mean_slip=round(robot.slip_sum / max(robot.moving_samples, 1), 4),
        max_sinkage_m=round(robot.sinkage_max_m, 4),
        stuck_s=round(robot.stuck_s, 2),
        energy_j=round(state.energy_j, 1),
        energy_per_m_j=round(state.energy_j / max(m.get("distance_m", 0.0), 1e-6), 1)
        if m.get("distance_m", 0.0) > 0.05 else math.inf,
    )
    return m


def soil_table(
    spec_for_seed: Callable[[int], WorldSpec],
    seeds: Sequence[int],
    cases: Sequence[SoilCase] = DEFAULT_CASES,
    camera: CameraConfig | None = None,
    max_time_s: float = 300.0,
) -> list[dict[str, Any]]:
    """Every case on every seed (same worlds, same seeds)."""
    return [run_soil_case(c, spec_for_seed(s), s, camera, max_time_s) for c in cases for s in seeds]


def summarize_table(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per case: runs completed, mean progress, lateral RMS, slip, sinkage, stuck time, energy per metre."""
    out = []
    for label in dict.fromkeys(r["case"] for r in rows):
        rs = [r for r in rows if r["case"] == label]

        def mean(key: str, rs: list[dict[str, Any]] = rs) -> float:
            vals = [float(r[key]) for r in rs if r.get(key) is not None and math.isfinite(float(r[key]))]
            return float(np.mean(vals)) if vals else math.nan

        out.append({
            "case": label,
            "runs": len(rs),
            "completed": sum(bool(r["completed"]) for r in rs),
            "row_fraction": mean("row_fraction"),
            "lateral_error_rms_m": mean("lateral_error_rms_m"),
            "lateral_error_max_m": mean("lateral_error_max_m"),
            "mean_slip": mean("mean_slip"),
            "max_sinkage_m": mean("max_sinkage_m"),
            "stuck_s": mean("stuck_s"),
            "sim_time_s": mean("sim_time_s"),
            "energy_per_m_j": mean("energy_per_m_j"),
            "end_reasons": ",".join(str(r["end_reason"]) for r in rs),
        })
    return out


def format_rows(rows: Sequence[dict[str, Any]], keys: Sequence[str]) -> str:
    """A plain-text (markdown) table of ``keys``."""
    def cell(v: Any) -> str:
        if isinstance(v, float):
            return f"{v:.3f}" if abs(v) < 100 else f"{v:.0f}"
        return str(v)

    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(cell(r.get(k, "")) for k in keys) + " |" for r in rows]
    return "\n".join(lines)


# ----------------------------------------------------------------- slip estimation
@dataclass(frozen=True)
class SpeedProfile:
    """A drive plan: (duration s, mode, speed m/s, steer rad) segments."""

    segments: tuple[tuple[float, SteeringMode, float, float], ...] = (
        (12.0, SteeringMode.TWO_WD, 0.4, 0.0),
        (6.0, SteeringMode.TWO_WD, 0.2, 0.3),
        (6.0, SteeringMode.TWO_WD, 0.5, -0.2),
        (4.0, SteeringMode.TWO_WD, 0.0, 0.0),
        (8.0, SteeringMode.TWO_WD, 0.3, 0.0),
    )


def uniform_soil(soil: Soil | None) -> Callable[[float, float], Soil | None]:
    return lambda x_m, y_m: soil


def patchy_soil(soft: Soil, wet: Soil, period_m: float = 3.0) -> Callable[[float, float], Soil | None]:
    """Stripes of ``wet`` under the left wheel track every ``period_m`` (a split-friction test field)."""
    def soil_at(x_m: float, y_m: float) -> Soil | None:
        return wet if (y_m > 0.0 and (x_m % period_m) < 0.4 * period_m) else soft
    return soil_at


@dataclass
class SlipEstimationResult:
    t_s: FloatArray
    true_slip: FloatArray  # (T, 4) realised slip of each wheel (simulator truth)
    est_slip: FloatArray  # (T, 4)
    true_overall: FloatArray
    est_overall: FloatArray
    moving: NDArray[np.bool_]
    metrics: dict[str, float] = field(default_factory=dict)


def slip_estimation_run(
    soil_at: Callable[[float, float], Soil | None],
    *,
    seed: int = 0,
    reference: str = "gps",
    profile: SpeedProfile = SpeedProfile(),
    dt_s: float = 0.02,
    robot_config_: SimRobotConfig | None = None,
) -> SlipEstimationResult:
    """Drive ``profile``; encoders (quantised, differenced) and a noisy ground-velocity reference feed the estimator.

    ``reference``: ``"gps"`` (10 Hz, 5 cm/s per axis, RTK-GPS Doppler velocity rotated into base_link by the
    true heading) or ``"vo"`` (visual odometry, 30 Hz, 2 cm/s + 2 % of the speed).  A gyro gives the yaw rate
    (0.005 rad/s noise) and the steering angles are measured.
    """
    from vinerow.estimation.slip import SlipEstimator, SlipEstimatorConfig, simulated_ground_velocity

    if reference not in ("gps", "vo"):
        raise ConfigError(f"reference must be 'gps' or 'vo', got {reference!r}")
    rng = np.random.default_rng([seed, 61])
    cfg = robot_config_ or SimRobotConfig()
    robot = SimRobot(cfg, start=Pose2D(), rng=np.random.default_rng([seed, 62]))
    rate_hz, std = (10.0, 0.05) if reference == "gps" else (30.0, 0.02)
    est = SlipEstimator(SlipEstimatorConfig(geometry=cfg.geometry, ground_speed_std_mps=std))
    ticks_to_rad = 2.0 * math.pi / cfg.geometry.ticks_per_turn
    prev_ticks = np.array(robot.state.encoder_ticks, dtype=np.float64)
    t_next = 0.0
    rows_t, ts, es, to, eo, mv = [], [], [], [], [], []
    t = 0.0
    enc_window: list[FloatArray] = []
    for duration, mode, speed, steer in profile.segments:
        for _ in range(round(duration / dt_s)):
            s = robot.step(DriveCommand(mode, speed, steer), dt_s, soil_at)
            t += dt_s
            ticks = np.array(s.encoder_ticks, dtype=np.float64)
            enc_window.append((ticks - prev_ticks) * ticks_to_rad / dt_s)
            prev_ticks = ticks
            enc_window = enc_window[-5:]  # 0.1 s moving average of the differenced counts
            omega = np.mean(enc_window, axis=0)
            ground: tuple[float, float] | None = None
            if t >= t_next - 1e-9:
                t_next += 1.0 / rate_hz
                noise = std if reference == "gps" else std + 0.02 * math.hypot(s.vx_mps, s.vy_mps)
                ground = simulated_ground_velocity((s.vx_mps, s.vy_mps), noise, rng)
            e = est.step(t, omega, ground, yaw_rate_radps=s.wz_radps + float(rng.normal(0, 0.005)),
                         wheel_angle_rad=s.wheel_angles_rad)
            rim = s.wheel_speeds_radps * cfg.geometry.wheel_radius_m
            ground_i = rim * (1.0 - s.wheel_slip)
            true_overall = 1.0 - float(np.mean(ground_i)) / float(np.mean(rim)) if float(np.mean(rim)) > 0.05 else 0.0
            rows_t.append(t)
            ts.append(s.wheel_slip.copy())
            es.append(e.slip.copy())
            to.append(true_overall)
            eo.append(e.overall_slip)
            mv.append(bool(np.all(np.abs(rim) > 0.1)) and s.speed_mps == speed)
    res = SlipEstimationResult(np.array(rows_t), np.array(ts), np.array(es), np.array(to), np.array(eo),
                               np.array(mv, dtype=bool))
    settle = res.t_s > 2.0
    sel = res.moving & settle
    err = np.abs(res.est_slip[sel] - res.true_slip[sel])
    res.metrics = {
        "wheel_slip_mae": float(err.mean()) if err.size else math.nan,
        "wheel_slip_p95": float(np.percentile(err, 95)) if err.size else math.nan,
        "overall_slip_mae": float(np.mean(np.abs(res.est_overall[sel] - res.true_overall[sel]))) if sel.any()
        else math.nan,
        "true_slip_mean": float(res.true_slip[sel].mean()) if sel.any() else math.nan,
        "samples": int(sel.sum()),
    }
    return res


# ----------------------------------------------------------------- dominant soil parameters
@dataclass(frozen=True)
class SoilParamResult:
    n_true: float
    phi_true_deg: float
    n_est: float
    phi_est_deg: float
    n_rel_error: float
    phi_rel_error: float
    samples: int
    slip_range: tuple[float, float]
    load_range_n: tuple[float, float]


def soil_param_run(
    soil: Soil,
    *,
    seed: int = 0,
    dt_s: float = 0.02,
    torque_std_nm: float = 0.05,
    sinkage_std_m: float = 3e-4,
    slip_std: float = 0.01,
    wheel_loads_n: tuple[float, float, float, float] = (120.0, 120.0, 175.0, 175.0),
    initial: tuple[float, float] = (1.0, 25.0),
) -> SoilParamResult:
    """Accelerate, cruise with tow loads of 0..40 N, brake; estimate (n, phi) from noisy wheel data.

    The front wheels carry more than the rear (a tank on the front), the tow load changes every few
    seconds and the speed ramps, so slip and load both vary.  Measurements: motor torque (current
    sensor), sinkage (a ranging sensor at the hub) and the slip (as the slip estimator gives it), each
    with Gaussian noise.  The other soil parameters (k_c, k_phi, c, K) are the known "empirical"
    values of [34], as chapter 2.2.3 assumes.
    """
    from vinerow.estimation.soil_params import estimate_dominant_params
    from vinerow.terramechanics.wheel import wheel_forces

    rng = np.random.default_rng([seed, 64])
    cfg = SimRobotConfig(wheel_loads_n=wheel_loads_n)
    robot = SimRobot(cfg, rng=np.random.default_rng([seed, 65]))
    soil_at = uniform_soil(soil)
    plan = [(4.0, 0.4, 0.0), (4.0, 0.4, 20.0), (4.0, 0.2, 40.0), (3.0, 0.5, 10.0), (3.0, 0.0, 0.0),
            (4.0, 0.3, 30.0), (2.0, 0.0, 0.0)]
    loads, slips, torques, sinks = [], [], [], []
    k = 0
    for duration, speed, tow in plan:
        robot.tow_resistance_n = tow
        for _ in range(round(duration / dt_s)):
            s = robot.step(DriveCommand(SteeringMode.TWO_WD, speed), dt_s, soil_at)
            k += 1
            if k % 5 or not np.all(np.abs(s.wheel_speeds_radps) * cfg.geometry.wheel_radius_m > 0.05):
                continue
            loads.append(s.wheel_loads_n.copy())
            slips.append(np.clip(s.wheel_slip + rng.normal(0, slip_std, 4), -1.0, 1.0))
            torques.append(s.wheel_torque_nm + rng.normal(0, torque_std_nm, 4))
            sinks.append(np.maximum(s.sinkage_m + rng.normal(0, sinkage_std_m, 4), 0.0))
    lo = np.concatenate(loads)
    sl = np.concatenate(slips)
    tq = np.concatenate(torques)
    zz = np.concatenate(sinks)
    g = cfg.geometry

    def predict(n: float, phi_deg: float, loads_n: FloatArray, slips_: FloatArray) -> tuple[FloatArray, FloatArray]:
        trial = replace(soil, n=n, phi_deg=phi_deg)
        f = wheel_forces(trial, g.wheel_radius_m, g.wheel_width_m, loads_n, slips_)
        return f.sinkage_m, f.torque_nm

    est = estimate_dominant_params(functools.partial(predict), lo, sl, tq, zz, initial=initial,
                                   sinkage_std_m=sinkage_std_m, torque_std_nm=torque_std_nm)
    return SoilParamResult(soil.n, soil.phi_deg, est.n, est.phi_deg, abs(est.n / soil.n - 1.0),
                           abs(est.phi_deg / soil.phi_deg - 1.0), int(lo.size),
                           (float(sl.min()), float(sl.max())), (float(lo.min()), float(lo.max())))


# ----------------------------------------------------------------- torque-driven wheels
@dataclass(frozen=True)
class TorqueDriveResult:
    strategy: str
    distance_m: float
    time_s: float
    mean_slip: float  # time-averaged mean of the four wheels
    energy_j: float
    energy_per_m_j: float
    mean_speed_mps: float
    max_slip: float


class TorqueDrive:
    """The robot's four wheels torque-driven in straight travel (a documented equivalent of a torque mode).

    Each wheel's spin is quasi-static: at motor torque ``T_i`` it runs at the slip where the soil's
    resisting torque equals ``T_i`` (:func:`~vinerow.terramechanics.traction.slip_at_torque`), and
    delivers that slip's drawbar pull; the body obeys ``m dv/dt = sum DP_i - F_tow``.  The heading is
    held (the steering takes the yaw moment of unequal pulls; not modelled here).  Drive power is
    ``sum T_i omega_i`` with ``omega_i = v / (r (1 - s_i))``, capped at the motor's ``max_rim_speed_mps / r``
    (a wheel at slip 1 spins at the motor limit).
    """

    def __init__(self, geometry: RobotGeometry, soils: Sequence[Soil], loads_n: Sequence[float],
                 speed_mps: float = 0.3, max_rim_speed_mps: float = 1.0) -> None:
        if len(soils) != 4 or len(loads_n) != 4:
            raise ConfigError("TorqueDrive needs four soils and four loads (RL, RR, FR, FL)")
        self.g = geometry
        self.soils = list(soils)
        self.loads = np.array(loads_n, dtype=np.float64)
        self.v = float(speed_mps)
        self.max_rim_speed_mps = float(max_rim_speed_mps)  # motor speed limit: a wheel at slip 1 spins at it
        self._cache: dict[tuple[int, float], tuple[float, float, float]] = {}

    def wheel(self, i: int, torque_nm: float) -> tuple[float, float, float]:
        """(slip, sinkage, drawbar pull) of wheel ``i`` at ``torque_nm`` (cached to 1 mN m)."""
        from vinerow.terramechanics.traction import slip_at_torque

        key = (i, round(torque_nm, 3))
        hit = self._cache.get(key)
        if hit is None:
            hit = slip_at_torque(self.soils[i], self.g.wheel_radius_m, self.g.wheel_width_m, float(self.loads[i]),
                                 key[1])
            self._cache[key] = hit
        return hit

    def step(self, torques_nm: FloatArray, tow_n: float, dt_s: float) -> tuple[FloatArray, float]:
        """Advance; returns (slips, drive power W)."""
        res = [self.wheel(i, float(torques_nm[i])) for i in range(4)]
        slips = np.array([r[0] for r in res])
        pull = float(sum(r[2] for r in res))
        mass = self.g.mass_kg
        self.v = max(0.0, self.v + dt_s * (pull - tow_n) / mass)
        rim = np.minimum(self.v / np.maximum(1.0 - slips, 1e-6), self.max_rim_speed_mps)
        omega = rim / self.g.wheel_radius_m
        power = float(np.sum(np.asarray(torques_nm) * omega))
        return slips, power


def torque_distribution_run(
    strategy: str,
    soils: Sequence[Soil],
    *,
    geometry: RobotGeometry | None = None,
    tow_n: float = 25.0,
    speed_mps: float = 0.3,
    distance_m: float = 10.0,
    dt_s: float = 0.05,
    seed: int = 0,
    slip_noise: float = 0.02,
    max_rim_speed_mps: float = 1.0,
) -> TorqueDriveResult:
    """Drive ``distance_m`` at ``speed_mps`` (PI speed control of the total torque) towing ``tow_n``.

    ``strategy``: ``"equal"`` (the thesis: one torque for all motors), ``"slip_feedback"``
    (:func:`~vinerow.terramechanics.traction.redistribute_by_slip` on the measured slips, which carry
    ``slip_noise``), ``"min_power"`` (:func:`~vinerow.terramechanics.traction.distribute_torque`'s
    model-based shares for the known soils and loads).
    """
    from vinerow.terramechanics.traction import distribute_torque, redistribute_by_slip

    if strategy not in ("equal", "slip_feedback", "min_power"):
        raise ConfigError(f"unknown strategy {strategy!r}")
    g = geometry or RobotGeometry()
    loads = [g.mass_kg * GRAVITY_M_S2 / 4.0] * 4
    drive = TorqueDrive(g, soils, loads, speed_mps, max_rim_speed_mps)
    rng = np.random.default_rng([seed, 66])
    shares = np.full(4, 0.25)
    if strategy == "min_power":
        dist = distribute_torque(list(soils), g.wheel_radius_m, g.wheel_width_m, loads, tow_n, strategy="min_power")
        shares = dist.torque_nm / float(np.sum(dist.torque_nm))
    # feed-forward: the total torque of the equal split that carries the tow, then PI on the speed
    eq = distribute_torque(list(soils), g.wheel_radius_m, g.wheel_width_m, loads, tow_n, strategy="equal_torque")
    total = float(np.sum(eq.torque_nm))
    integ = 0.0
    x = t = energy = slip_time = 0.0
    max_slip = 0.0
    slips = np.zeros(4)
    while x < distance_m and t < 10.0 * distance_m / speed_mps:
        err = speed_mps - drive.v
        integ = min(max(integ + err * dt_s, -1.0), 1.0)  # anti-windup
        cmd = max(0.0, total + 40.0 * err + 20.0 * integ)
        if strategy == "slip_feedback":
            # the target follows the best-gripping wheel: soft soil has no absolute "good" slip
            measured = np.clip(slips + rng.normal(0, slip_noise, 4), -1.0, 1.0)
            target = min(0.95, max(0.05, float(np.min(measured)) + 0.1))
            wanted = redistribute_by_slip(1.0, measured, target_slip=target, softness=0.1)
            wanted = np.maximum(wanted, 0.1)  # every wheel keeps some torque: a towed wheel only drags
            shares += (dt_s / 1.0) * (wanted / float(np.sum(wanted)) - shares)  # 1 s low pass
            torques = cmd * shares
        else:
            torques = cmd * shares
        slips, power = drive.step(torques, tow_n, dt_s)
        x += drive.v * dt_s
        t += dt_s
        energy += power * dt_s
        slip_time += float(np.mean(slips)) * dt_s
        max_slip = max(max_slip, float(np.max(slips)))
    return TorqueDriveResult(strategy, x, t, slip_time / max(t, 1e-9), energy, energy / max(x, 1e-9),
                             x / max(t, 1e-9), max_slip)
