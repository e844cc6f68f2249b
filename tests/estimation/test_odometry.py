"""Encoder odometry: per-mode ICR kinematics, exact arcs, bad data handling, accuracy against SimRobot."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vinerow.config import RobotGeometry
from vinerow.errors import ConfigError, LogFormatError, VehicleError
from vinerow.estimation.odometry import (
    EncoderReading,
    OdometryConfig,
    WheelOdometry,
    arc_displacement,
    format_encoder_line,
    mode_basis,
    odometry_from_lines,
    parse_encoder_line,
    unwrap_delta,
)
from vinerow.records import DriveCommand, SteeringMode
from vinerow.sim.robot import SimRobot

M = SteeringMode
G = RobotGeometry()
TPM = G.ticks_per_turn / (2 * math.pi * G.wheel_radius_m)  # ticks per metre of rim
LOCK = math.radians(30)


def reading(t: float, d: tuple[float, float, float, float], mode: SteeringMode = M.TWO_WD, w: float = 0.0):  # type: ignore[no-untyped-def]
    return EncoderReading(t, tuple(round(x * TPM) for x in d), mode, w)  # type: ignore[arg-type]


def test_straight_line() -> None:
    odo = WheelOdometry()
    assert odo.update(reading(0.0, (0, 0, 0, 0))) is None  # the first reading is the reference
    est = odo.update(reading(1.0, (1.0, 1.0, 1.0, 1.0)))
    assert est is not None
    assert est.pose.x_m == pytest.approx(1.0, abs=1e-3)
    assert est.pose.y_m == 0.0
    assert est.vx_mps == pytest.approx(1.0, abs=1e-3)
    assert est.distance_m == pytest.approx(1.0, abs=1e-3)


def test_side_and_its_straight_wheels_variant() -> None:
    odo = WheelOdometry()
    odo.update(reading(0.0, (0, 0, 0, 0), M.SIDE, -1))
    est = odo.update(reading(1.0, (0.5, 0.5, 0.5, 0.5), M.SIDE, -1))
    assert est is not None
    assert est.pose.y_m == pytest.approx(0.5, abs=1e-3)  # counts up = rolling towards +y
    est = odo.update(reading(2.0, (1.0, 1.0, 1.0, 1.0), M.SIDE, 0))  # B.6: side with W = 0 drives forward
    assert est is not None
    assert est.pose.x_m == pytest.approx(0.5, abs=1e-3)


def test_circ_quarter_turn_both_ways() -> None:
    r = math.hypot(0.58, 0.75) / 2
    arc = r * math.pi / 2
    odo = WheelOdometry()
    odo.update(reading(0.0, (0, 0, 0, 0), M.CIRC, -1))
    est = odo.update(reading(1.0, (-arc, arc, arc, -arc), M.CIRC, -1))
    assert est is not None
    assert est.pose.yaw_rad == pytest.approx(math.pi / 2, abs=1e-3)
    assert est.pose.x_m == pytest.approx(0.0, abs=1e-12)
    est = odo.update(reading(2.0, (0.0, 0.0, 0.0, 0.0), M.CIRC, -1))
    assert est is not None
    assert est.pose.yaw_rad == pytest.approx(0.0, abs=1e-3)


def test_two_wd_arc_matches_the_icr_geometry() -> None:
    a, k = mode_basis(M.TWO_WD, 1.0, G)
    radius = 0.29 + 0.75 / math.tan(LOCK)  # B.6 cir2wd[1]
    assert a[2] == pytest.approx(1 / radius)
    # rear wheels: |R -+ T/2| / R; fronts: sqrt(L^2 + (R -+ T/2)^2) / R, as B.6's W = 1 branch (left turn)
    assert k == pytest.approx(
        [(radius - 0.29) / radius, (radius + 0.29) / radius,
         math.hypot(0.75, radius + 0.29) / radius, math.hypot(0.75, radius - 0.29) / radius]
    )
    a4, k4 = mode_basis(M.FOUR_WD, -1.0, G)
    r4 = -(0.29 + 0.375 / math.tan(LOCK))
    assert a4 == pytest.approx([1.0, 0.0, 1 / r4])
    assert k4[0] == pytest.approx(math.hypot(0.375, r4 - 0.29) / abs(r4))  # RL outer on a right turn


def test_backwards_in_a_turn_goes_backwards() -> None:
    # B.6 takes |dst| so reversing in a turn integrated as forward; vinerow keeps the sign
    _, k = mode_basis(M.TWO_WD, 1.0, G)
    odo = WheelOdometry()
    odo.update(reading(0.0, (0, 0, 0, 0), M.TWO_WD, 1))
    est = odo.update(reading(1.0, tuple(-0.3 * k), M.TWO_WD, 1))  # type: ignore[arg-type]
    assert est is not None
    assert est.pose.x_m < 0
    assert est.pose.yaw_rad < 0


@settings(max_examples=80, derandomize=True, deadline=None)
@given(ax=st.floats(-1, 1), ay=st.floats(-1, 1), aw=st.floats(-3, 3), s=st.floats(-2, 2))
def test_arc_is_exact_against_fine_integration(ax: float, ay: float, aw: float, s: float) -> None:
    a = np.array([ax, ay, aw])
    dx, dy, dth = arc_displacement(a, s)
    n = 4000
    x = y = th = 0.0
    h = s / n
    for _i in range(n):
        mid = th + 0.5 * aw * h
        x += (math.cos(mid) * ax - math.sin(mid) * ay) * h
        y += (math.sin(mid) * ax + math.cos(mid) * ay) * h
        th += aw * h
    assert (dx, dy, dth) == pytest.approx((x, y, th), abs=1e-6)


def test_wraparound() -> None:
    assert unwrap_delta(-(2**31) + 5, 2**31 - 5) == 10
    assert unwrap_delta(2**31 - 5, -(2**31) + 5) == -10
    assert unwrap_delta(3, 1, bits=16) == 2
    odo = WheelOdometry()
    base = 2**31 - 100
    odo.update(EncoderReading(0.0, (base,) * 4))
    n = 1000  # 100 ticks to the wrap, then 900 more
    wrapped = ((base + n + 2**31) % 2**32) - 2**31
    est = odo.update(EncoderReading(1.0, (wrapped,) * 4))
    assert est is not None
    assert est.pose.x_m == pytest.approx(n * G.metres_per_tick)


def test_repeated_backwards_and_glitch_lines_are_skipped_without_a_jump() -> None:
    odo = WheelOdometry()
    odo.update(reading(0.0, (0, 0, 0, 0)))
    odo.update(reading(1.0, (0.5,) * 4))
    assert odo.update(reading(1.0, (0.6,) * 4)) is None  # repeated stamp
    assert odo.update(reading(0.5, (0.55,) * 4)) is None  # backwards
    assert odo.update(EncoderReading(1.5, (10**8,) * 4)) is None  # glitch: 10^8 ticks in 0.5 s
    est = odo.update(reading(2.0, (1.0,) * 4))
    assert est is not None
    assert est.pose.x_m == pytest.approx(1.0, abs=1e-3)  # nothing lost, nothing jumped
    assert odo.skipped == 3
    assert "repeated" in odo.warnings[0]
    assert "backwards" in odo.warnings[1]
    assert "implausible" in odo.warnings[2]


def test_counter_reset_is_reseated_after_repeated_jumps() -> None:
    odo = WheelOdometry(OdometryConfig(reseat_after=2))
    odo.update(reading(0.0, (0, 0, 0, 0)))
    odo.update(reading(1.0, (1.0,) * 4))
    jump = 10**9
    odo.update(EncoderReading(2.0, (jump,) * 4))
    odo.update(EncoderReading(3.0, (jump,) * 4))  # second jump in a row: new reference
    est = odo.update(EncoderReading(4.0, (jump + round(0.5 * TPM),) * 4))
    assert est is not None
    assert est.pose.x_m == pytest.approx(1.5, abs=1e-3)


def test_bad_readings_are_skipped() -> None:
    odo = WheelOdometry()
    assert odo.update(EncoderReading(math.nan, (0, 0, 0, 0))) is None
    assert odo.update(EncoderReading(0.0, (0, 0, 0))) is None  # type: ignore[arg-type]
    assert odo.update(EncoderReading(0.0, (0, 0, 0, 0), M.TWO_WD, 3.0)) is None
    assert odo.skipped == 3
    with pytest.raises(VehicleError):
        mode_basis(M.TWO_WD, math.nan, G)
    with pytest.raises(ConfigError):
        OdometryConfig(counter_bits=7)
    with pytest.raises(ConfigError):
        OdometryConfig(max_wheel_speed_mps=0.0)


def test_covariance_grows_and_stays_symmetric() -> None:
    odo = WheelOdometry()
    odo.update(reading(0.0, (0, 0, 0, 0), M.TWO_WD, 1))
    _, k = mode_basis(M.TWO_WD, 1.0, G)
    traces = []
    for i in range(1, 30):
        odo.update(reading(float(i), tuple(0.2 * i * k), M.TWO_WD, 1))  # type: ignore[arg-type]
        p = odo.covariance
        assert p == pytest.approx(p.T)
        assert np.all(np.linalg.eigvalsh(p) >= -1e-15)
        traces.append(np.trace(p))
    assert all(b > a for a, b in itertools.pairwise(traces))


def test_csv_line_round_trip_and_errors() -> None:
    r = EncoderReading(1.25, (1, -2, 3, 2**31 - 1), M.SIDE, -1.0)
    assert parse_encoder_line(format_encoder_line(r)) == r
    assert parse_encoder_line(" 2.0, 10.0, 11, 12, -13.0, circ, -1 ").ticks == (10, 11, 12, -13)  # B.6-style floats
    bad_lines = (
        "1,2,3", "x,1,2,3,4,2wd,0", "1,1,2,3,4,3wd,0", "1,1,2,3,4,2wd,2", "nan,1,2,3,4,2wd,0", "1,1.5,2,3,4,2wd,0",
        "1,inf,2,3,4,2wd,0"
    )
    for bad in bad_lines:
        with pytest.raises(LogFormatError):
            parse_encoder_line(bad)


def test_log_header_errors() -> None:
    with pytest.raises(LogFormatError, match="empty"):
        odometry_from_lines([])
    with pytest.raises(LogFormatError, match="header"):
        odometry_from_lines(["time,a,b,c,d,mode,steer", "0,0,0,0,0,2wd,0"])
    with pytest.raises(LogFormatError, match=r"no usable.*line 2: expected 7"):
        odometry_from_lines(["stamp,RL,RR,FR,FL,mode,steer", "garbage"])


# ------------------------------------------------------------ against SimRobot
def _run(mode: SteeringMode, steer: float, speed: float, distance: float, noise: float = 0.0) -> tuple[float, float]:
    from vinerow.sim.robot import SimRobotConfig

    robot = SimRobot(SimRobotConfig(encoder_noise_ticks=noise), rng=np.random.default_rng(3))
    dt = 0.05
    for _ in range(round(6.0 / dt)):  # wheels into the mode and steering angle first
        robot.step(DriveCommand(mode, 0.0, steer), dt)
    odo = WheelOdometry()
    odo.update(robot.encoder_reading())
    travelled = 0.0
    while travelled < distance:
        s = robot.step(DriveCommand(mode, speed, steer), dt)
        travelled += abs(s.speed_mps) * dt  # rim distance (circ: wheel travel)
        odo.update(robot.encoder_reading())
    truth, est = robot.state.pose, odo.pose
    pos_err = math.hypot(truth.x_m - est.x_m, truth.y_m - est.y_m)
    yaw_err = abs(math.atan2(math.sin(truth.yaw_rad - est.yaw_rad), math.cos(truth.yaw_rad - est.yaw_rad)))
    return pos_err / travelled, math.degrees(yaw_err)


@pytest.mark.parametrize(
    ("mode", "steer", "speed"),
    [
        (M.TWO_WD, LOCK, 0.5),  # 2wd turning with the 30 deg steering
        (M.TWO_WD, -LOCK, -0.4),  # reversing in a right turn
        (M.TWO_WD, 0.0, 0.8),
        (M.FOUR_WD, LOCK, 0.5),
        (M.FOUR_WD, -LOCK, 0.5),
        (M.SIDE, 0.0, -0.3),
        (M.CIRC, 0.0, 0.4),  # 30 m of wheel travel
    ],
)
def test_accuracy_against_sim_ground_truth_30_m(mode: SteeringMode, steer: float, speed: float) -> None:
    rel, yaw_deg = _run(mode, steer, speed, 30.0)
    assert rel < 0.005  # issue 4: < 0.5 % of the distance
    assert yaw_deg < 1.0  # and < 1 degree


def test_accuracy_with_encoder_read_jitter() -> None:
    rel, yaw_deg = _run(M.FOUR_WD, LOCK, 0.5, 30.0, noise=1.0)
    assert rel < 0.005
    assert yaw_deg < 1.0


# ------------------------------------------------------------ B.6 transcribed
def _b6_velocity(state: str, w: int, dg: np.ndarray, dt: float) -> tuple[float, float, float]:
    """Appendix B.6 lines 13-21 and 59-130, transcribed (``dg = le - ce`` there; here the forward-positive deltas)."""
    big_r = 0.13
    enc_res = (np.pi * 2) / 4096
    diag = np.sqrt(0.58**2 + 0.75**2) / 2
    steerang = np.pi / 6
    width, depth = 0.58, 0.75
    cir2wd = np.array([depth / 2, (width / 2) + depth * np.tan(np.pi / 2 - steerang), 0])
    cir4wd = np.array([0, (width / 2) + (depth / 2) * np.tan(np.pi / 2 - steerang), 0])
    if state == "circ":
        dth = big_r * enc_res * (np.abs(dg)).mean() / diag
        return 0.0, 0.0, float(np.sign(dg[1]) * dth / dt)
    if state in ("2wd", "4wd") and w == 0:
        return float(big_r * enc_res * dg.mean() / dt), 0.0, 0.0
    dst = big_r * enc_res * dg
    if state == "2wd" and w == -1:
        dst = (1 / dt) * np.array([dst[0] / (width / 2 + cir2wd[1]), dst[1] / (cir2wd[1] - width / 2),
                                   dst[2] / np.sqrt(depth**2 + (cir2wd[1] - width / 2) ** 2),
                                   dst[3] / np.sqrt(depth**2 + (cir2wd[1] + width / 2) ** 2)])
        omg = np.array([0, 0, (np.abs(dst)).mean()])
        vel = np.cross(-omg, cir2wd)
        return float(vel[0]), float(vel[1]), float(-omg[2])
    if state == "2wd" and w == 1:
        dst = (1 / dt) * np.array([dst[0] / (cir2wd[1] - width / 2), dst[1] / (width / 2 + cir2wd[1]),
                                   dst[2] / np.sqrt(depth**2 + (cir2wd[1] + width / 2) ** 2),
                                   dst[3] / np.sqrt(depth**2 + (cir2wd[1] - width / 2) ** 2)])
        omg = np.array([0, 0, (np.abs(dst)).mean()])
        vel = np.cross(omg, np.array([cir2wd[0], -cir2wd[1], cir2wd[2]]))
        return float(vel[0]), float(vel[1]), float(omg[2])
    if state == "4wd" and w == -1:
        dss = (1 / dt) * np.array([dst[0] / np.sqrt((depth / 2) ** 2 + (cir4wd[1] + width / 2) ** 2),
                                   dst[1] / np.sqrt((depth / 2) ** 2 + (cir4wd[1] - width / 2) ** 2),
                                   dst[2] / np.sqrt((depth / 2) ** 2 + (cir4wd[1] - width / 2) ** 2),
                                   dst[3] / np.sqrt((depth / 2) ** 2 + (cir4wd[1] + width / 2) ** 2)])
        omg = np.array([0, 0, (np.abs(dss)).mean()])
        vel = np.cross(-omg, cir4wd)
        return float(vel[0]), float(vel[1]), float(-omg[2])
    assert state == "4wd"
    assert w == 1
    dss = (1 / dt) * np.array([dst[0] / np.sqrt((depth / 2) ** 2 + (cir4wd[1] - width / 2) ** 2),
                               dst[1] / np.sqrt((depth / 2) ** 2 + (cir4wd[1] + width / 2) ** 2),
                               dst[2] / np.sqrt((depth / 2) ** 2 + (cir4wd[1] + width / 2) ** 2),
                               dst[3] / np.sqrt((depth / 2) ** 2 + (cir4wd[1] - width / 2) ** 2)])
    omg = np.array([0, 0, (np.abs(dss)).mean()])
    vel = np.cross(omg, np.array([cir4wd[0], -cir4wd[1], cir4wd[2]]))
    return float(vel[0]), float(vel[1]), float(omg[2])


@pytest.mark.parametrize(("mode", "w"), [(M.TWO_WD, -1), (M.TWO_WD, 1), (M.FOUR_WD, -1), (M.FOUR_WD, 1),
                                         (M.TWO_WD, 0), (M.CIRC, -1)])
def test_velocities_match_the_listing_forward_and_differ_in_reverse(mode: SteeringMode, w: int) -> None:
    _, k = mode_basis(mode, float(w), G)
    for sign in (1.0, -1.0):
        ticks = np.round(sign * 0.4 * k * TPM).astype(int)  # 0.4 m of motion in 1 s
        odo = WheelOdometry()
        odo.update(EncoderReading(0.0, (0, 0, 0, 0), mode, float(w)))
        est = odo.update(EncoderReading(1.0, tuple(int(t) for t in ticks), mode, float(w)))  # type: ignore[arg-type]
        assert est is not None
        b6 = _b6_velocity(mode.value, w, ticks.astype(float), 1.0)
        ours = (est.vx_mps, est.vy_mps, est.wz_radps)
        if sign > 0 or mode is M.CIRC or w == 0:
            assert ours == pytest.approx(b6, abs=2e-4)  # the ICR terms of both W branches are right
        else:
            assert ours == pytest.approx(tuple(-v for v in b6), abs=2e-4)  # B.6 drives forward when reversing
            assert b6[0] > 0


def test_slip_makes_wheel_odometry_over_read() -> None:
    """On soil the encoders see the rim travel: the distance reads (1 - slip)^-1 too long."""
    robot = SimRobot(slip_model=lambda soil, r, w, n: (0.2, 0.01))
    odo = WheelOdometry()
    odo.update(robot.encoder_reading())
    for _ in range(400):
        robot.step(DriveCommand(M.TWO_WD, 0.5), 0.05, lambda x, y: "soil")  # type: ignore[arg-type,return-value]
        odo.update(robot.encoder_reading())
    assert odo.pose.x_m == pytest.approx(robot.state.pose.x_m / 0.8, rel=1e-3)


# ------------------------------------------------------------ reliability of the log path
from vinerow.estimation.odometry import odometry_from_bytes  # noqa: E402

HEADER = "stamp,RL,RR,FR,FL,mode,steer"


def _log(n: int, stamp: Any = None) -> list[str]:
    lines = [HEADER]
    for i in range(n):
        t = f"{0.1 * i:.6f}" if stamp is None or i != n // 2 else stamp
        lines.append(f"{t},{40 * i},{40 * i},{40 * i},{40 * i},2wd,0")
    return lines


@pytest.mark.parametrize("text", ["1_000", "inf", "nan", "0x10", "1e", ".", "+-1", "١٢", "1,0"])
def test_only_plain_numbers(text: str) -> None:
    with pytest.raises(LogFormatError):
        parse_encoder_line(f"{text},1,2,3,4,2wd,0")
    with pytest.raises(LogFormatError):
        parse_encoder_line(f"1,{text},2,3,4,2wd,0")


@pytest.mark.parametrize("outlier", ["1e308", "1e11", "5000", "-40"])
def test_one_absurd_stamp_costs_one_line(outlier: str) -> None:
    clean = odometry_from_lines(_log(100))
    res = odometry_from_lines(_log(100, outlier))
    assert res.skipped == 1
    assert res.lines == 100
    assert res.final.pose.x_m == pytest.approx(clean.final.pose.x_m, abs=1e-9)


def test_a_mostly_unusable_log_is_refused() -> None:
    lines = _log(200)
    bad = [lines[0], lines[1]] + [ln.replace(",2wd,", ",9wd,") for ln in lines[2:]]
    with pytest.raises(LogFormatError, match="no usable log: 101 of 200 data lines are malformed"):
        odometry_from_lines(bad)  # stops reading as soon as the log cannot pass
    res = odometry_from_lines(bad[:1] + lines[1:120] + bad[120:])  # 119 of 200 usable: above half
    assert res.used == 119
    with pytest.raises(LogFormatError, match="no usable log: 21 of 200"):
        odometry_from_lines(bad[:1] + lines[1:120] + bad[120:], min_used_fraction=0.9)
    stamps_back = [HEADER] + [f"{10 - 0.01 * i:.3f},{i},{i},{i},{i},2wd,0" for i in range(50)]
    with pytest.raises(LogFormatError, match="only 1 of 50 data lines are usable"):
        odometry_from_lines(stamps_back)  # every stamp goes backwards: well-formed lines, one usable


def test_log_path_matches_update_one_reading_at_a_time() -> None:
    from vinerow.sim.robot import SimRobotConfig

    robot = SimRobot(SimRobotConfig(encoder_noise_ticks=1.0), rng=np.random.default_rng(5))
    plan = [(M.TWO_WD, 0.4, LOCK / 2)] * 60 + [(M.FOUR_WD, 0.3, -LOCK)] * 60 + [(M.SIDE, 0.2, 0.0)] * 40
    plan += [(M.CIRC, 0.3, 0.0)] * 60
    odo = WheelOdometry()
    lines = [HEADER]
    for mode, speed, steer in plan:
        robot.step(DriveCommand(mode, speed, steer), 0.05)
        r = robot.encoder_reading()
        lines.append(format_encoder_line(r))
        odo.update(parse_encoder_line(lines[-1]))
    res = odometry_from_lines(lines)
    assert res.skipped == odo.skipped
    assert res.final.pose.x_m == pytest.approx(odo.pose.x_m, abs=1e-9)
    assert res.final.pose.y_m == pytest.approx(odo.pose.y_m, abs=1e-9)
    assert res.final.pose.yaw_rad == pytest.approx(odo.pose.yaw_rad, abs=1e-9)
    np.testing.assert_allclose(res.final.covariance, odo.covariance, rtol=1e-9, atol=1e-15)
    assert res.final.distance_m == pytest.approx(odo.distance_m, rel=1e-12)


@given(st.floats(-1e6, 1e6, allow_nan=False), st.sampled_from(["{!r}", "{:.6f}", "{:.3e}", "{:.17g}"]))
@settings(max_examples=200, deadline=None)
def test_compiled_number_parsing_is_exact(value: float, fmt: str) -> None:
    text = fmt.format(value)
    res = odometry_from_bytes(f"{HEADER}\n{text},0,0,0,0,2wd,0\n".encode())
    assert res.stamps[0] == float(text)


def test_glitch_and_reseat_reasons_kept() -> None:
    lines = _log(20)
    lines[10] = "0.950000,99999999,0,0,0,2wd,0"
    res = odometry_from_lines(lines)
    assert res.skipped == 1
    assert "implausible counter jump" in res.warnings[0]
    assert res.warnings[0].startswith("line 11:")
