"""Row ends, Dubins headland turns and the mission sequencer on synthetic inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from support import wall
from vinerow.control.interface import ControlInputs
from vinerow.control.plan import BlockPlan
from vinerow.control.rows import (
    LearnedLine,
    Mission,
    MissionConfig,
    PathFollower,
    RowEndConfig,
    RowEndDetector,
    RowSide,
    TurnConfig,
    choose_turn,
    dubins_path,
    face_point,
)
from vinerow.control.tracking import GapConfig, TrackingConfig
from vinerow.errors import ConfigError, InputError
from vinerow.estimation.filters import ConstantVelocityKalman
from vinerow.estimation.localisation import RowAnchoring
from vinerow.records import Decision, Pose2D, WallSide

# --- Dubins ------------------------------------------------------------------------------------


def test_dubins_known_answers() -> None:
    straight = dubins_path(Pose2D(0, 0, 0), Pose2D(5, 0, 0), 1.0)
    assert straight.length_m == pytest.approx(5.0)
    u_turn = dubins_path(Pose2D(0, 0, 0), Pose2D(0, 2.6, math.pi), 1.3)
    assert u_turn.word == "LSL"
    assert u_turn.length_m == pytest.approx(math.pi * 1.3)


@settings(max_examples=100, derandomize=True, deadline=None)
@given(
    st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-4, 4)),
    st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-4, 4)),
    st.floats(0.5, 2.0),
)
def test_dubins_reaches_the_goal_with_bounded_curvature(a, b, radius: float) -> None:
    start, goal = Pose2D(*a), Pose2D(*b)
    path = dubins_path(start, goal, radius)
    end = path.points[-1]
    assert math.hypot(end[0] - goal.x_m, end[1] - goal.y_m) < 1e-5
    assert np.all(np.abs(path.points[:, 3]) <= 1.0 / radius + 1e-12)
    assert path.length_m >= math.hypot(goal.x_m - start.x_m, goal.y_m - start.y_m) - 1e-9
    assert path.arc_lengths_m[-1] == pytest.approx(path.length_m, rel=1e-3)


def test_dubins_bad_input() -> None:
    with pytest.raises(ConfigError):
        dubins_path(Pose2D(), Pose2D(1, 0, 0), 0.0)
    with pytest.raises(InputError):
        dubins_path(Pose2D(math.nan, 0, 0), Pose2D(1, 0, 0), 1.0)


def test_choose_turn_is_the_dubins_turn_at_the_configured_radius() -> None:
    cfg = TurnConfig()
    start, goal = Pose2D(0, 0, 0), Pose2D(-2.0, 0.85, math.pi)
    turn = choose_turn(start, goal, 6.0, cfg)
    ref = dubins_path(start, goal, cfg.radius_m)
    assert turn.word == ref.word
    assert turn.length_m == pytest.approx(ref.length_m)


def test_path_follower_tracks_a_u_turn() -> None:
    cfg = TurnConfig()
    path = dubins_path(Pose2D(0, 0, 0), Pose2D(0, 0.85, math.pi), cfg.radius_m)
    fol = PathFollower(path, cfg)
    x, y, yaw, dt = 0.0, 0.0, 0.0, 0.02
    worst = 0.0
    for _ in range(5000):
        cmd = fol.step(Pose2D(x, y, yaw))
        assert abs(cmd.wz_radps) <= cmd.vx_mps * cfg.max_curvature_per_m + 1e-12
        x += cmd.vx_mps * math.cos(yaw) * dt
        y += cmd.vx_mps * math.sin(yaw) * dt
        yaw += cmd.wz_radps * dt
        d = np.min(np.hypot(path.points[:, 0] - x, path.points[:, 1] - y))
        worst = max(worst, d)
        if fol.remaining_m < 0.05:
            break
    assert fol.remaining_m < 0.05
    assert worst < 0.15
    assert abs(y - 0.85) < 0.05
    assert abs(math.cos(yaw) + 1) < 0.025  # within 12 deg: the entry straight absorbs the rest


# --- row ends ----------------------------------------------------------------------------------


def test_row_end_detector_ignores_a_three_metre_gap() -> None:
    det = RowEndDetector()
    x = 0.0
    ended_at = None
    for _ in range(4000):
        x += 0.01
        seen = x < 10.0 and not (4.0 <= x < 7.0)  # a 3 m gap, then the real end at 10 m
        if det.update(Pose2D(x, 0.0, 0.0), seen) and ended_at is None:
            ended_at = x
    assert ended_at is not None
    assert ended_at == pytest.approx(10.0 + RowEndConfig().threshold_m, abs=0.02)  # 3 m gap + 1 m margin
    assert det.last_seen is not None
    assert det.last_seen.x_m == pytest.approx(10.0, abs=0.02)


def test_row_end_detector_needs_a_first_sighting_and_config_checks() -> None:
    det = RowEndDetector()
    assert not any(det.update(Pose2D(0.1 * i, 0, 0), False) for i in range(100))
    with pytest.raises(ConfigError):
        RowEndConfig(max_gap_m=0.0)
    with pytest.raises(ConfigError):
        RowEndConfig(margin_m=-1.0)


# --- the mission on a synthetic alley ----------------------------------------------------------

ROW_LEN = 20.0
FACE_A = 0.0  # north face of row 0 (wall on the right driving +x)
FACE_B = 2.05  # south face of row 1 (wall on the right driving -x)
# the plan of that alley: rows 2.5 m apart (0.45 m canopies), only its two faces
PLAN = BlockPlan(rows=2, spacing_m=2.5, headland_m=6.0, max_sides=2)
ONE_SIDE = BlockPlan(rows=1, spacing_m=2.5, headland_m=6.0, max_sides=1)


def _measure(x: float, y: float, yaw: float, gaps: list[tuple[float, float]], shift_after_m: float = 0.0,
             shift_at_m: float = ROW_LEN, blind_below_m: float = 0.2,
             face_b_m: float = FACE_B) -> tuple[float, float] | None:
    """A camera looking right at the x of base_link: distance and heading to the face on the right.

    Face A moves ``shift_after_m`` towards the robot from ``shift_at_m`` on; closer than ``blind_below_m`` the
    camera sees nothing (the D435's minimum range from a camera mounted beside base_link).
    """
    if not 0.0 <= x <= ROW_LEN or any(a <= x < b for a, b in gaps):
        return None
    c = math.cos(yaw)
    if c > 0.77:  # driving +x: face A on the right
        d, rel = y - FACE_A - (shift_after_m if x >= shift_at_m else 0.0), yaw
    elif c < -0.77:
        d, rel = face_b_m - y, (yaw - math.pi + math.pi) % (2 * math.pi) - math.pi
    else:
        return None
    if not blind_below_m < d < 1.5:
        return None
    return d, math.degrees(rel)


def run_mission(gaps: list[tuple[float, float]], rng: np.random.Generator, duration_s: float = 200.0,
                config: MissionConfig | None = None, odom_yaw_drift_per_m: float = 0.0, **camera: float):
    """The mission on two faces of a 20 m alley from :data:`PLAN` (the robot starts at the first face's start).

    The odometry it gets drifts in yaw by ``odom_yaw_drift_per_m``.
    """
    cfg = config or MissionConfig(plan=PLAN)
    mission = Mission(cfg, RowAnchoring(cfg.anchor_length_m))
    kf = ConstantVelocityKalman()
    x, y, yaw, v, dt = 0.0, 0.6, 0.0, 0.0, 1 / 30
    ox, oy, oyaw = x, y, yaw  # the odometry's pose
    log = []
    for k in range(int(duration_s / dt)):
        t = k * dt
        m = _measure(x, y, yaw, gaps, **camera)
        w = None if m is None else wall(m[0] + rng.normal(0, 0.004), m[1] + rng.normal(0, 0.3), t)
        est = kf.update(w, t)
        out = mission.step(ControlInputs(est, w, t, pose=Pose2D(ox, oy, oyaw)))
        if out.reset_filter:
            kf.reset()
        log.append((t, x, y, yaw, out.phase, out.row_side, out.decision))
        if out.phase == "done" or (out.decision is Decision.STOP and out.phase == "follow"):
            break
        v += max(-0.05 / 3, min(0.05 / 3, out.command.vx_mps - v))
        kappa = out.command.wz_radps / out.command.vx_mps if out.command.vx_mps > 0 else 0.0
        x += v * math.cos(yaw) * dt
        y += v * math.sin(yaw) * dt
        yaw += v * kappa * dt
        ox += v * math.cos(oyaw) * dt
        oy += v * math.sin(oyaw) * dt
        oyaw += v * (kappa + odom_yaw_drift_per_m) * dt
    return mission, log


def test_mission_follows_both_sides_through_gaps_and_locates_the_ends(rng: np.random.Generator) -> None:
    mission, log = run_mission([(6.0, 9.0), (13.0, 14.0)], rng)
    assert log[-1][4] == "done"
    assert [e.row_side for e in mission.row_ends] == [0, 1]
    assert mission.row_ends[0].progress_m == pytest.approx(ROW_LEN, abs=0.25)
    assert mission.row_ends[1].progress_m == pytest.approx(ROW_LEN, abs=0.25)
    # no gap taken for an end: the first end is found beyond the row, not at 6-9 m or 13-14 m
    assert mission.row_ends[0].detected_at.x_m > ROW_LEN
    # the turn stays in the headland, beyond the row end
    turning = [r for r in log if r[4] == "turn"]
    assert turning
    assert min(r[1] for r in turning) > ROW_LEN + 0.5
    # each side is followed at 0.6 m inside the row (after a 3 m settling on entry)
    side0 = np.array([r[2] for r in log if r[4] == "follow" and r[5] == 0 and 3.0 < r[1] < ROW_LEN])
    side1 = np.array([r[2] for r in log if r[4] == "follow" and r[5] == 1 and 1.0 < r[1] < ROW_LEN - 3.0])
    assert np.sqrt(np.mean((side0 - 0.6) ** 2)) < 0.02
    assert np.sqrt(np.mean((FACE_B - side1 - 0.6) ** 2)) < 0.03
    entering1 = [FACE_B - r[2] - 0.6 for r in log if r[5] == 1 and r[4] == "follow" and ROW_LEN - 1.0 < r[1] <= ROW_LEN]
    assert entering1
    assert max(abs(e) for e in entering1) < 0.10  # lateral error on entering the next row


@pytest.mark.parametrize(("offset_m", "blind_below_m", "entry_offset_m"),
                         [(-0.15, 0.46, 0.0), (0.35, 0.2, 0.0), (-0.3, 0.2, 0.1), (-0.3, 0.46, 0.1)])
def test_the_next_side_is_found_where_it_is_within_the_plans_tolerance(offset_m: float, blind_below_m: float,
                                                                       entry_offset_m: float,
                                                                       rng: np.random.Generator) -> None:
    """Row 1's face closer or farther than the plan's spacing puts it: found, entered and followed.

    With a camera blind below 0.46 m (the D435 beside base_link) a closer face is not seen from the entry line:
    the robot moves away from it until it is.  A face 0.3 m closer needs ``entry_offset_m`` (the default 0 would
    hand over 0.3 m from it, too close to follow).
    """
    face_b = FACE_B + offset_m
    cfg = MissionConfig(plan=PLAN, entry_offset_m=entry_offset_m)
    mission, log = run_mission([], rng, config=cfg, face_b_m=face_b, blind_below_m=blind_below_m)
    assert log[-1][4] == "done"
    assert [e.row_side for e in mission.row_ends] == [0, 1]
    side1 = np.array([face_b - r[2] for r in log if r[4] == "follow" and r[5] == 1 and 2.0 < r[1] < ROW_LEN - 4.0])
    assert np.max(np.abs(side1 - 0.6)) < 0.05


def test_a_face_beyond_the_plans_tolerance_is_a_safe_stop(rng: np.random.Generator) -> None:
    """Row 1's face 0.7 m farther than the plan says (tolerance 0.4 m): not the side sought; stop, never turn in."""
    mission, log = run_mission([], rng, face_b_m=FACE_B + 0.7)
    assert [e.row_side for e in mission.row_ends] == [0]
    assert log[-1][4] == "stopped"
    assert log[-1][6] is Decision.STOP
    out = mission.step(ControlInputs(None, None, 1e4, pose=Pose2D(log[-1][1], log[-1][2], log[-1][3])))
    assert out.cause == "side_not_found"


def test_mission_says_which_side_and_stops_at_the_end(rng: np.random.Generator) -> None:
    mission, log = run_mission([], rng)
    sides_seen = [r[5] for r in log]
    assert sides_seen[0] == 0
    assert 1 in sides_seen
    assert log[-1][6] is Decision.STOP
    out = mission.step(ControlInputs(None, None, 1e6, pose=Pose2D(0, 0, 0)))
    assert out.phase == "done"
    assert out.command.is_zero
    assert "complete" in out.reason


def test_mission_config_checks() -> None:
    with pytest.raises(ConfigError, match=r"MissionConfig\.plan"):
        MissionConfig(plan=None)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="first_face"):
        MissionConfig(plan=BlockPlan(rows=2, spacing_m=2.5, headland_m=6.0, first_face="left"))
    with pytest.raises(ConfigError):
        RowSide((0, 0), (0.5, 0))
    with pytest.raises(ConfigError):
        TurnConfig(turn_radius_factor=0.5)
    with pytest.raises(ConfigError, match="turn_fit_m"):
        MissionConfig(plan=PLAN, turn_fit_m=0.0)
    m = Mission(MissionConfig(plan=ONE_SIDE), RowAnchoring())
    m.step(ControlInputs(None, None, 1.0, pose=Pose2D()))
    with pytest.raises(InputError):
        m.step(ControlInputs(None, None, 0.5, pose=Pose2D()))
    with pytest.raises(InputError):
        m.step(ControlInputs(None, None, 2.0, pose=Pose2D(math.nan, 0, 0)))


def test_mission_is_entering_until_it_is_entry_zone_m_into_the_side() -> None:
    mission = Mission(MissionConfig(plan=ONE_SIDE, entry_zone_m=1.0), RowAnchoring())
    assert mission.phase == "enter"
    assert mission.entering
    seen = wall(0.6, 0.0, 0.0)
    mission.step(ControlInputs(None, None, 0.0, pose=Pose2D(0.0, FACE_A + 0.6, 0.0)))  # the start: the plan frame
    assert mission.phase == "enter"
    mission.step(ControlInputs(None, seen, 0.5, pose=Pose2D(0.2, FACE_A + 0.6, 0.0)))
    assert mission.phase == "follow"
    assert mission.entering  # 0.2 m into the side
    mission.step(ControlInputs(None, seen, 1.0, pose=Pose2D(0.9, FACE_A + 0.6, 0.0)))
    assert mission.entering
    mission.step(ControlInputs(None, seen, 2.0, pose=Pose2D(1.1, FACE_A + 0.6, 0.0)))
    assert not mission.entering  # past the entry zone: partial planes are row ends and gap edges again
    with pytest.raises(ConfigError):
        MissionConfig(plan=ONE_SIDE, entry_zone_m=0.0)
    with pytest.raises(ConfigError):
        MissionConfig(plan=ONE_SIDE, entry_zone_m=math.inf)


def test_mission_stops_when_the_next_side_is_never_seen(rng: np.random.Generator) -> None:
    mission = Mission(MissionConfig(plan=ONE_SIDE), RowAnchoring())
    x, dt = 0.0, 1 / 30
    out = None
    for k in range(3000):
        out = mission.step(ControlInputs(None, None, k * dt, pose=Pose2D(x, 0.6, 0.0)))
        x += out.command.vx_mps * dt
        if out.phase == "stopped":
            break
    assert out is not None
    assert out.phase == "stopped"
    assert out.command.is_zero
    assert "not found" in out.reason


def test_map_aided_row_end_fires_after_one_metre_near_the_known_end() -> None:
    det = RowEndDetector()
    det.update(Pose2D(0.0, 0, 0), True)
    assert not det.update(Pose2D(1.2, 0, 0), False, remaining_m=5.0)  # far from the known end: a gap
    assert det.update(Pose2D(1.2, 0, 0), False, remaining_m=0.2)  # near the end: 1.2 m > min_blind_m
    camera_only = RowEndDetector(RowEndConfig(expected_end_tolerance_m=None))
    camera_only.update(Pose2D(0.0, 0, 0), True)
    assert not camera_only.update(Pose2D(1.2, 0, 0), False, remaining_m=0.2)
    assert not camera_only.update(Pose2D(3.6, 0, 0), False, remaining_m=0.2)  # within 3 m gap + 1 m margin
    assert camera_only.update(Pose2D(4.1, 0, 0), False, remaining_m=0.2)


def test_mission_stops_for_an_obstacle_ahead() -> None:
    m = Mission(MissionConfig(plan=ONE_SIDE), RowAnchoring())
    out = m.step(ControlInputs(None, wall(0.6, 0.0), 0.0, obstacle_ahead_m=0.3, pose=Pose2D(0.0, 0.6, 0.0)))
    assert out.decision is Decision.STOP
    assert "in front" in out.reason


# --- a face too close to see beyond a gap (block_gaps seed 4) -------------------------------------

LONG_PLAN = BlockPlan(rows=2, spacing_m=2.5, headland_m=6.0, max_sides=2, row_length_m=ROW_LEN,
                      row_length_uncertainty_m=0.0)

# beyond a 3 m gap the face is 0.2 m closer; the camera sees nothing closer than 0.46 m (0.29 m mount offset +
# the D435's 0.175 m minimum range), so the robot, dead-reckoning at 0.6 m, arrives blind at 0.4 m
BLIND_FACE = {"shift_after_m": 0.2, "shift_at_m": 9.0, "blind_below_m": 0.46}


def test_a_face_too_close_to_see_beyond_a_gap_is_not_a_row_end(rng: np.random.Generator) -> None:
    """The mechanism of the false row end of block_gaps seed 4, and the fix: search outward, map guard.

    Row anchoring off (as before the rows were learned).  The plan gives the row's length (the map guard).
    """
    old = MissionConfig(plan=LONG_PLAN, tracking=TrackingConfig(gaps=GapConfig(search_after_m=None)),
                        row_end=RowEndConfig(max_early_end_m=None), anchor_length_m=None)
    mission, _ = run_mission([(6.0, 9.0)], rng, config=old, **BLIND_FACE)
    assert mission.row_ends
    assert mission.row_ends[0].progress_m < 7.0  # before the fix: the gap taken for the end
    # the map guard alone: no false end (no turn through the canopy), the controller stops at its blind limit
    guard = MissionConfig(plan=LONG_PLAN, tracking=TrackingConfig(gaps=GapConfig(search_after_m=None)),
                          anchor_length_m=None)
    mission, log = run_mission([(6.0, 9.0)], rng, config=guard, **BLIND_FACE)
    assert not mission.row_ends
    assert log[-1][6] is Decision.STOP
    assert log[-1][4] == "follow"
    last = Pose2D(log[-1][1], log[-1][2], log[-1][3])
    assert "lost row" in mission.step(ControlInputs(None, None, 1e4, pose=last)).reason
    # the defaults: blind longer than a gap, the robot moves away from the face, sees it again and goes on
    mission, log = run_mission([(6.0, 9.0)], rng, config=MissionConfig(plan=LONG_PLAN, anchor_length_m=None),
                               **BLIND_FACE)
    assert log[-1][4] == "done"
    assert [e.row_side for e in mission.row_ends] == [0, 1]
    assert mission.row_ends[0].progress_m == pytest.approx(ROW_LEN, abs=0.25)
    side0 = np.array([r[2] - BLIND_FACE["shift_after_m"] for r in log
                      if r[4] == "follow" and r[5] == 0 and 12.0 < r[1] < ROW_LEN])
    assert np.max(np.abs(side0 - 0.6)) < 0.05  # back on the line 3 m after the gap


def test_row_end_map_guard() -> None:
    det = RowEndDetector()
    det.update(Pose2D(0.0, 0, 0), True)
    assert not any(det.update(Pose2D(0.1 * k, 0, 0), False, remaining_m=14.0) for k in range(1, 100))
    assert det.update(Pose2D(10.0, 0, 0), False, remaining_m=2.0)  # near the mapped end: the 4 m threshold
    off = RowEndDetector(RowEndConfig(max_early_end_m=None))
    off.update(Pose2D(0.0, 0, 0), True)
    assert off.update(Pose2D(4.1, 0, 0), False, remaining_m=14.0)
    with pytest.raises(ConfigError):
        RowEndConfig(max_early_end_m=-1.0)


@pytest.mark.parametrize("drift_deg_per_m", [0.2, -0.3])
def test_learned_rows_keep_the_turn_on_the_row_when_odometry_drifts(drift_deg_per_m: float,
                                                                     rng: np.random.Generator) -> None:
    """Odometry whose yaw drifts by 0.2-0.3 deg per metre: 20 m of row put it 1.2-1.8 m sideways (a 250 m row of
    the endurance scenario drifted 1.2 m in the simulator).  The row's line is learned in the same odometry, so
    the turn planned from its end still enters the next side, with the row anchoring and without it.  The drift
    over the turn itself (about 8 m of path, 1.6-2.4 deg of yaw) is not corrected: with the default
    ``entry_offset_m`` of 0 the robot reached the next face too close to follow (a stop); 0.1 m absorbs it."""
    drift = math.radians(drift_deg_per_m)
    for anchor in (10.0, None):
        cfg = MissionConfig(plan=PLAN, anchor_length_m=anchor, entry_offset_m=0.1)
        mission, log = run_mission([], rng, config=cfg, odom_yaw_drift_per_m=drift)
        assert log[-1][4] == "done"
        assert [e.row_side for e in mission.row_ends] == [0, 1]
        side1 = np.array([FACE_B - r[2] for r in log if r[4] == "follow" and r[5] == 1 and 2.0 < r[1] < 18.0])
        assert np.max(np.abs(side1 - 0.6)) < 0.05


def test_to_map_applies_the_correction() -> None:
    m = Mission(MissionConfig(plan=LONG_PLAN), RowAnchoring())
    p = Pose2D(1.0, 2.0, 0.3)
    assert m.to_map(p) == p  # no correction yet
    with pytest.raises(ConfigError):
        MissionConfig(plan=LONG_PLAN, anchor_length_m=0.0)


# --- rows learned while driving ---------------------------------------------------------------------


def test_face_point_known_answers() -> None:
    assert face_point(Pose2D(1.0, 0.6, 0.0), 0.6, 0.0, WallSide.RIGHT) == pytest.approx((1.0, 0.0))
    assert face_point(Pose2D(0.0, 0.0, math.pi / 2), 0.5, 0.0, WallSide.LEFT) == pytest.approx((-0.5, 0.0))
    # nose turned 10 deg away from a wall on the right: the face runs 10 deg right of the robot's yaw
    fx, fy = face_point(Pose2D(0.0, 0.0, 0.0), 1.0, 10.0, WallSide.RIGHT)
    assert math.atan2(fy, fx) == pytest.approx(math.radians(-100.0))


def test_the_learned_line_follows_a_curved_face() -> None:
    """A face on a 35 m radius: the learned points lie on it (no chord); the fit is its local direction."""
    radius, d = 35.0, 0.6
    line = LearnedLine(WallSide.RIGHT)
    prev = 0.0
    for k in range(401):  # 20 m, a plane every 5 cm; turning left, the face on the right outside
        a = k * 0.05 / radius
        pose = Pose2D((radius - d) * math.sin(a), radius - (radius - d) * math.cos(a), a)
        line.add(pose, d, 0.0, k * 0.05 - prev)
        prev = k * 0.05
    pts = line.all_points()
    r = np.hypot(pts[:, 0], pts[:, 1] - radius)
    assert np.max(np.abs(r - radius)) < 2e-3  # on the curve (a chord over 20 m would be 1.4 m off)
    assert line.length_m == pytest.approx(20.0, abs=0.2)
    fit = line.fit(4.0)
    assert fit is not None
    tangent_2m_back = (20.0 - 2.0) / radius
    assert math.atan2(fit[1][1], fit[1][0]) == pytest.approx(tangent_2m_back, abs=math.radians(0.5))
    first = line.fit(4.0, first=True)
    assert first is not None
    assert math.atan2(first[1][1], first[1][0]) == pytest.approx(2.0 / radius, abs=math.radians(0.5))
    assert LearnedLine(WallSide.RIGHT).fit(4.0) is None
