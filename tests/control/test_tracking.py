"""The continuous tracking controller: signs, limits, safety, and a small closed loop with delay."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from support import wall
from vinerow.control.interface import ControlInputs
from vinerow.control.safety import SafetyConfig
from vinerow.control.tracking import GapConfig, TrackingConfig, TrackingController, TrackingLawConfig
from vinerow.errors import ConfigError, InputError
from vinerow.estimation.filters import ConstantVelocityKalman
from vinerow.records import Decision, Pose2D, RowEstimate


def closed_loop(
    speed: float,
    rng: np.random.Generator,
    duration_s: float = 40.0,
    sigma_d: float = 0.005,
    sigma_h: float = 0.5,
    y0: float = 0.7,
    yaw0_deg: float = 3.0,
    gap: tuple[float, float] | None = None,
    config: TrackingConfig | None = None,
    gap_plane_m: float | None = None,
    shift_after_gap_m: float = 0.0,
):
    """Bicycle model about the rear axle, wall face along y = 0 on the right.

    Vehicle layer as the brief describes it: commands sampled at 10 Hz and
    applied one tick later (0.1 s delay), speed ramp 0.05 m/s per tick,
    steering angle rate-limited to 60 deg/s; camera at 30 Hz.  Beyond the gap
    the face is ``shift_after_gap_m`` farther away (the log's y stays the
    distance to the face before the gap).
    """
    cfg = config or TrackingConfig(speed_mps=speed)
    ctl, kf = TrackingController(cfg), ConstantVelocityKalman()
    L, dt = 0.75, 1 / 300
    x, y, yaw, v, steer = 0.0, y0, math.radians(yaw0_deg), 0.0, 0.0
    pending, applied = (0.0, 0.0), (0.0, 0.0)
    log = []
    n_steps = int(duration_s / dt)
    for i in range(n_steps):
        t = i * dt
        if i % 10 == 0:  # camera frame, 30 Hz
            seen = gap is None or not (gap[0] <= x <= gap[1])
            d = y + (shift_after_gap_m if gap is not None and x > gap[1] else 0.0)
            m = wall(d + rng.normal(0, sigma_d), math.degrees(yaw) + rng.normal(0, sigma_h), t) if seen else None
            if not seen and gap_plane_m is not None and x > gap[0] + 0.4:  # something else seen through the gap
                m = wall(gap_plane_m + rng.normal(0, 0.01), 8.0 + rng.normal(0, 3.0), t)
            est = kf.update(m, t)
            out = ctl.step(ControlInputs(est, m, t))
            latest = (out.command.vx_mps, out.command.wz_radps)
            log.append((t, x, y, yaw, out.decision, out.command))
        if i % 30 == 0:  # vehicle tick, 10 Hz: apply the command received one tick earlier
            applied, pending = pending, latest
        v_target, wz_target = applied
        v += max(-0.5 * dt, min(0.5 * dt, v_target - v))
        steer_target = math.atan2(wz_target * L, v_target) if v_target > 1e-6 else 0.0
        steer += max(-math.radians(60) * dt, min(math.radians(60) * dt, steer_target - steer))
        x += v * math.cos(yaw) * dt
        y += v * math.sin(yaw) * dt
        yaw += v * math.tan(steer) / L * dt
    return log


def _errors(log, after_x: float):
    ys = np.array([r[2] for r in log if r[1] > after_x])
    yaws = np.array([r[3] for r in log if r[1] > after_x])
    return ys - 0.6, np.degrees(yaws)


@pytest.mark.parametrize(("speed", "rms_max", "max_max"), [(0.5, 0.02, 0.06), (1.0, 0.025, 0.06)])
def test_closed_loop_with_delay_meets_the_issue_targets_in_a_kinematic_model(
    speed: float, rms_max: float, max_max: float, rng: np.random.Generator
) -> None:
    log = closed_loop(speed, rng, duration_s=24.0 / speed)
    e, h = _errors(log, after_x=4.0)  # after the initial 10 cm / 3 deg transient
    assert np.sqrt(np.mean(e**2)) < rms_max
    assert np.max(np.abs(e)) < max_max
    assert np.sqrt(np.mean(h**2)) < 1.0
    assert all(r[4] in (Decision.TRACK, Decision.SLOW) for r in log[1:])


def test_converges_from_an_offset_without_overshooting_much(rng: np.random.Generator) -> None:
    log = closed_loop(0.5, rng, duration_s=30.0, y0=0.9, yaw0_deg=0.0, sigma_d=0.0, sigma_h=0.0)
    ys = np.array([r[2] for r in log])
    assert abs(ys[-1] - 0.6) < 0.005
    assert ys.min() > 0.6 - 0.03  # overshoot under 10 % of the 0.3 m step


def test_crosses_a_three_metre_gap_without_stopping(rng: np.random.Generator) -> None:
    log = closed_loop(0.5, rng, duration_s=40.0, gap=(8.0, 11.0))
    in_gap = [r for r in log if 8.2 < r[1] < 10.8]
    assert in_gap
    assert all(r[4] is Decision.SLOW for r in in_gap)
    assert all(r[5].vx_mps > 0 for r in log[1:])
    e, _ = _errors([r for r in log if 8.0 < r[1] < 12.0], after_x=0.0)
    assert np.max(np.abs(e)) < 0.05


def test_a_plane_seen_through_a_gap_is_not_taken_for_the_face(rng: np.random.Generator) -> None:
    log = closed_loop(0.5, rng, duration_s=40.0, gap=(8.0, 10.0), gap_plane_m=0.9)
    e, _ = _errors([r for r in log if 8.0 < r[1] < 12.0], after_x=0.0)
    assert np.max(np.abs(e)) < 0.05
    in_gap = [r for r in log if 8.6 < r[1] < 9.8]
    assert all(r[4] is Decision.SLOW for r in in_gap)


def test_signs_right_and_left_walls() -> None:
    right = TrackingController(TrackingConfig())
    out = right.step(ControlInputs(None, wall(0.8, 0.0), 0.0))  # too far from a wall on the right: turn right
    assert out.command.wz_radps < 0
    out = TrackingController(TrackingConfig()).step(ControlInputs(None, wall(0.6, 5.0), 0.0))  # nose away: back right
    assert out.command.wz_radps < 0
    left = TrackingController(TrackingConfig(wall_side="left"))
    assert left.step(ControlInputs(None, wall(0.8, 0.0), 0.0)).command.wz_radps > 0


def test_steering_limit_2wd_and_4wd_matches_the_vehicle_kinematics() -> None:
    from vinerow.config import RobotGeometry
    from vinerow.records import SteeringMode
    from vinerow.vehicle.kinematics import turn_radius_m

    geo = RobotGeometry()
    for mode, smode in (("2wd", SteeringMode.TWO_WD), ("4wd", SteeringMode.FOUR_WD)):
        ctl = TrackingController(TrackingConfig(mode=mode, law=TrackingLawConfig(k_psi_per_m=50.0)))
        out = ctl.step(ControlInputs(None, wall(0.6, 30.0), 0.0))
        radius = abs(turn_radius_m(smode, math.radians(30), geo))  # ICR at full lock, vehicle layer
        assert abs(out.command.wz_radps) == pytest.approx(out.command.vx_mps / radius)


def test_stops_after_timeout_and_says_why() -> None:
    ctl = TrackingController(TrackingConfig(safety=SafetyConfig(max_blind_distance_m=1.0)))
    assert ctl.step(ControlInputs(None, None, 0.0)).decision is Decision.STOP  # never seen the row: do not start blind
    ctl.step(ControlInputs(None, wall(0.6, 0.0), 0.1))
    t, out = 0.1, None
    for _ in range(300):
        t += 1 / 30
        out = ctl.step(ControlInputs(RowEstimate(stamp_s=t, distance_m=0.6, heading_deg=0.0, measured=False), None, t))
        if out.decision is Decision.STOP:
            break
    assert out is not None
    assert out.decision is Decision.STOP
    assert out.command.is_zero
    assert "lost row" in out.reason
    assert 3.5 < t < 4.5  # 1 m at half of 0.5 m/s


@pytest.mark.parametrize(
    ("d", "h", "decision", "text"),
    [
        (0.2, 0.0, Decision.STOP, "too close"),
        (0.6, 80.0, Decision.SLOW, "across the row"),
        (0.6, -95.0, Decision.SLOW, "across the row"),
        (4.0, 0.0, Decision.SLOW, "absurd"),
    ],
)
def test_absurd_distance_and_wall_in_front(d: float, h: float, decision: Decision, text: str) -> None:
    ctl = TrackingController()
    ctl.step(ControlInputs(None, wall(0.6, 0.0), 0.0))
    for k in range(3):  # a too-close wall must persist for SafetyConfig.too_close_frames frames
        out = ctl.step(ControlInputs(None, wall(d, h), (k + 1) / 30))
    assert out.decision is decision
    assert text in out.reason


def test_slows_when_uncertain() -> None:
    ctl = TrackingController()
    cov = np.diag([1.0, 1.0, 1.0, 0.1**2])
    out = ctl.step(ControlInputs(RowEstimate(stamp_s=0.0, distance_m=0.6, heading_deg=0.0, covariance=cov), None, 0.0))
    assert out.decision is Decision.SLOW
    assert out.command.vx_mps == pytest.approx(0.5 * 0.05 / 0.1)
    assert "uncertain" in out.reason


def test_bad_inputs() -> None:
    with pytest.raises(ConfigError):
        TrackingConfig(speed_mps=0.0)
    with pytest.raises(ConfigError):
        TrackingConfig(wall_side="up")
    with pytest.raises(ConfigError):
        TrackingConfig(mode="side")
    ctl = TrackingController()
    ctl.step(ControlInputs(None, wall(0.6, 0.0), 1.0))
    with pytest.raises(InputError):
        ctl.step(ControlInputs(None, wall(0.6, 0.0), 0.0))


@settings(max_examples=80, derandomize=True, deadline=None)
@given(
    st.floats(0.1, 1.5),
    st.lists(
        st.tuples(st.floats(0.0, 0.3), st.one_of(st.none(), st.tuples(st.floats(0.0, 5.0), st.floats(-89.0, 89.0)))),
        min_size=1,
        max_size=60,
    ),
)
def test_command_limits_always_hold(speed: float, steps) -> None:
    cfg = TrackingConfig(speed_mps=speed)
    ctl = TrackingController(cfg)
    t = 0.0
    for dt, m in steps:
        t += dt
        out = ctl.step(ControlInputs(None, None if m is None else wall(m[0], m[1]), t))
        c = out.command
        assert all(math.isfinite(v) for v in (c.vx_mps, c.vy_mps, c.wz_radps))
        assert 0.0 <= c.vx_mps <= speed + 1e-12
        assert c.vy_mps == 0.0
        assert abs(c.wz_radps) <= c.vx_mps * cfg.max_curvature_per_m + 1e-12
        if out.decision is Decision.STOP:
            assert c.is_zero


# --- gaps: odometry dead reckoning, heading memory, re-acquisition ---------------------------------


def test_dead_reckoning_uses_odometry_when_given() -> None:
    """The robot really turns 5 deg in a gap (the commands said straight): odometry carries that into psi."""
    ctl = TrackingController(TrackingConfig())
    ctl.step(ControlInputs(None, wall(0.6, 0.0), 0.0, pose=Pose2D(0.0, 0.0, 0.0)))
    yaw = math.radians(5.0)
    out = None
    for k in range(1, 31):  # 1 m blind at 1 m/s, yawed 5 deg left (away from a wall on the right)
        s = k / 30
        out = ctl.step(ControlInputs(None, None, s, pose=Pose2D(s * math.cos(yaw), s * math.sin(yaw), yaw)))
    assert out is not None
    assert out.decision is Decision.SLOW
    assert math.degrees(ctl.psi_rad) == pytest.approx(5.0, abs=0.01)
    assert ctl.e_m == pytest.approx(math.sin(yaw) * (29 / 30), abs=0.01)  # the first odom step lacks yaw
    assert out.command.wz_radps < 0  # steering back to the line
    with pytest.raises(InputError):
        ctl.step(ControlInputs(None, None, 2.0, pose=(0.0, 0.0, 0.0)))  # type: ignore[arg-type]


def test_dead_reckoning_counts_the_chassis_sliding_sideways() -> None:
    """Blind, the robot crabs 5 cm to the left (away from the wall on the right) without turning: e grows 5 cm."""
    ctl = TrackingController(TrackingConfig())
    ctl.step(ControlInputs(None, wall(0.6, 0.0), 0.0, pose=Pose2D(0.0, 0.0, 0.0)))
    for k in range(1, 11):
        s = k / 30
        ctl.step(ControlInputs(None, None, s, pose=Pose2D(0.3 * s, 0.15 * s, 0.0)))
    assert ctl.e_m == pytest.approx(0.05, abs=1e-9)
    assert ctl.psi_rad == pytest.approx(0.0, abs=1e-12)


def test_a_gap_starts_from_the_averaged_heading_not_the_last_plane() -> None:
    """Planes at 0 deg for 2 m, then one at +4 deg just before the gap: dead reckoning starts near 0 deg."""
    ctl = TrackingController(TrackingConfig())
    t = 0.0
    for k in range(60):
        t = k / 30
        ctl.step(ControlInputs(None, wall(0.6, 0.0, t), t, pose=Pose2D(t, 0.0, 0.0)))
    t += 1 / 30
    ctl.step(ControlInputs(None, wall(0.6, 4.0, t), t, pose=Pose2D(t, 0.0, 0.0)))
    assert math.degrees(ctl.psi_rad) == pytest.approx(4.0)
    t += 1 / 30
    ctl.step(ControlInputs(None, None, t, pose=Pose2D(t, 0.0, 0.0)))
    assert abs(math.degrees(ctl.psi_rad)) < 0.5
    off = TrackingController(TrackingConfig(gaps=GapConfig(heading_memory_m=0.0)))
    off.step(ControlInputs(None, wall(0.6, 4.0, 0.0), 0.0, pose=Pose2D(0.0, 0.0, 0.0)))
    off.step(ControlInputs(None, None, 1 / 30, pose=Pose2D(1 / 30, 0.0, 0.0)))
    assert math.degrees(off.psi_rad) == pytest.approx(4.0)


def _blind_then(ctl: TrackingController, planes: list[tuple[float, float]]) -> list[bool]:
    """2 m without planes at 0.5 m/s (odometry straight), then the given planes one a frame: followed or not."""
    ctl.step(ControlInputs(None, wall(0.6, 0.0, 0.0), 0.0, pose=Pose2D(0.0, 0.0, 0.0)))
    t = 0.0
    for _ in range(120):
        t += 1 / 30
        ctl.step(ControlInputs(None, None, t, pose=Pose2D(0.5 * t, 0.0, 0.0)))
    out = []
    for d, h in planes:
        t += 1 / 30
        step = ctl.step(ControlInputs(None, wall(d, h, t), t, pose=Pose2D(0.5 * t, 0.0, 0.0)))
        out.append(step.reason.startswith("raw"))
    return out


def test_after_a_gap_a_face_is_taken_once_its_planes_agree_with_each_other() -> None:
    # the face beyond the gap is 12 cm farther: within the dead-reckoning window, and consistent
    followed = _blind_then(TrackingController(TrackingConfig()), [(0.72, 1.0)] * 60)
    assert not followed[0]  # probation
    assert followed[-1]  # after 0.3 m of agreeing planes
    # planes that jump about (trunks, posts, the far canopy) never pass the probation
    jumpy = [(0.72, 1.0), (0.82, 8.0)] * 30
    assert not any(_blind_then(TrackingController(TrackingConfig()), jumpy))


def test_after_a_gap_a_closer_parallel_face_is_taken_at_once() -> None:
    # 12 cm closer than dead reckoning: the robot may be heading into it
    assert _blind_then(TrackingController(TrackingConfig()), [(0.48, -3.0)]) == [True]
    # a closer plane across the row (an end face) is not
    assert _blind_then(TrackingController(TrackingConfig()), [(0.48, -30.0)]) == [False]


# --- after a gap: recovery gains, search outward --------------------------------------------------


def _settle_distance(log, gap_end: float, shift: float, band: float = 0.03) -> tuple[float, float]:
    """Distance after the gap until the robot stays within ``band`` of the new line, and the overshoot beyond it."""
    after = [(r[1], r[2] + shift - 0.6) for r in log if r[1] > gap_end]
    last_out = max((x for x, e in after if abs(e) > band), default=gap_end)
    overshoot = max(0.0, -min(e for _, e in after) if shift > 0 else max(e for _, e in after))
    return last_out - gap_end, overshoot


def test_after_a_gap_the_recovery_gains_bring_the_robot_back_faster() -> None:
    """Beyond a 2 m gap the face is 0.15 m farther: raised gains halve the distance back onto the line.

    With low base gains (2.0 and 0.6 /m; the recovery is off by default, the default gains 4.0 and 1.5 /m are
    that high all the time).
    """
    shift = 0.15
    runs = {}
    for g in (1.0, 2.0):
        cfg = TrackingConfig(gaps=GapConfig(recover_gain=g), law=TrackingLawConfig(k_psi_per_m=2.0, k_e_per_m=0.6))
        log = closed_loop(0.5, np.random.default_rng(5), duration_s=40.0, y0=0.6, yaw0_deg=0.0, gap=(6.0, 8.0),
                          config=cfg, shift_after_gap_m=shift)
        runs[g] = _settle_distance(log, 8.0, shift)
    (slow, _), (fast, overshoot) = runs[1.0], runs[2.0]
    assert fast < 0.65 * slow
    assert overshoot < 0.02


def test_recovery_gain_ramps_with_the_offset_and_ends() -> None:
    ctl = TrackingController(TrackingConfig(gaps=GapConfig(recover_gain=2.0)))
    assert ctl.recovery.gain(0.2) == 1.0  # no gap yet
    assert _blind_then(ctl, [(0.45, 0.0)]) == [True]  # a closer parallel face after a gap: taken at once
    c = ctl.config.gaps
    assert ctl.recovery.gain(0.0) == 1.0
    assert ctl.recovery.gain(0.5 * sum(c.recover_band_m)) == pytest.approx(0.5 * (1 + c.recover_gain))
    assert ctl.recovery.gain(-0.2) == c.recover_gain
    ctl.step(ControlInputs(None, wall(0.6, 0.0, 10.0), 10.0))  # on the line: the recovery ends
    assert ctl.recovery.gain(0.2) == 1.0


def test_blind_longer_than_a_gap_searches_away_from_the_face() -> None:
    for side, sign in (("right", 1.0), ("left", -1.0)):
        cfg = TrackingConfig(wall_side=side, safety=SafetyConfig(max_blind_distance_m=6.0))
        ctl = TrackingController(cfg)
        ctl.step(ControlInputs(None, wall(0.6, 0.0, 0.0), 0.0, pose=Pose2D(0.0, 0.0, 0.0)))
        t, outs = 0.0, []
        gaps = cfg.gaps
        assert gaps.search_after_m is not None
        while ctl._watch.blind_distance_m < gaps.search_after_m + 0.5:  # commanded distance, 0.25 m/s
            t += 1 / 30
            blind = ctl._watch.blind_distance_m
            outs.append(ctl.step(ControlInputs(None, None, t, pose=Pose2D(0.25 * t, 0.0, 0.0))))
            if blind + 0.25 / 30 < gaps.search_after_m:
                assert "searching" not in outs[-1].reason  # a gap: straight on
        assert ctl.recovery.search_m == pytest.approx(gaps.search_rate * 0.5, abs=0.01)
        assert "searching" in outs[-1].reason
        assert sign * outs[-1].command.wz_radps > 0  # turning away from the face
        ctl.step(ControlInputs(None, wall(0.6, 0.0, t + 0.1), t + 0.1, pose=Pose2D(0.25 * t, 0.0, 0.0)))
        assert ctl.recovery.search_m == 0.0


def test_recovery_and_search_config_checks() -> None:
    for bad in ({"recover_gain": 0.5}, {"recover_band_m": (0.06, 0.02)}, {"recover_band_m": (0.0, math.inf)},
                {"search_after_m": 0.0}, {"search_rate": -1.0}, {"recover_max_m": math.nan}):
        with pytest.raises(ConfigError):
            GapConfig(**bad)  # type: ignore[arg-type]


def test_a_known_row_direction_replaces_the_memory_in_gaps_when_they_agree() -> None:
    """The face ran 2 deg off the row before the gap (a bend): with the row's direction the gap is driven along it."""

    def psi_in_gap(row_dir_deg: float | None, odom: bool = True) -> float:
        ctl = TrackingController(TrackingConfig())
        if row_dir_deg is not None:
            ctl.set_row_direction(math.radians(row_dir_deg))
        t = 0.0
        for k in range(90):  # 1.5 m at 0.5 m/s along x; the planes say the robot is yawed 2 deg off the face
            t = k / 30
            ctl.step(ControlInputs(None, wall(0.6, 2.0, t), t, pose=Pose2D(0.5 * t, 0.0, 0.0) if odom else None))
        t += 1 / 30
        ctl.step(ControlInputs(None, None, t, pose=Pose2D(0.5 * t, 0.0, 0.0) if odom else None))
        return math.degrees(ctl.psi_rad)

    assert psi_in_gap(None) == pytest.approx(2.0, abs=0.1)  # the remembered face direction
    assert psi_in_gap(0.0) == pytest.approx(0.0, abs=0.1)  # the row's: 2 deg from memory, within the gate
    assert psi_in_gap(10.0) == pytest.approx(2.0, abs=0.1)  # a map 8 deg off the memory is not trusted
    # no odometry: the commanded yaw has no common frame with a map, the memory is used
    assert psi_in_gap(0.0, odom=False) == pytest.approx(psi_in_gap(None, odom=False))
    with pytest.raises(InputError):
        TrackingController().set_row_direction(math.nan)
