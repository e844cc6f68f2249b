"""Headland turns of a four-wheel-steer robot: known answers, the choice, refusals, the footprint in the headland."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from vinerow.control.turns import (
    MANOEUVRES,
    Headland,
    Manoeuvre,
    TurnPlannerConfig,
    choose_turn,
    footprint_corners,
    mode_change_s,
    plan_turn,
    turn_options,
)
from vinerow.errors import ConfigError, InputError
from vinerow.records import Pose2D, SteeringMode
from vinerow.sim.loop import LoopConfig
from vinerow.vehicle.modes import ModeConfig, transition_pulses

CFG = TurnPlannerConfig()
HL, HW = 0.505, 0.33
END = 30.0  # the row-end line x = 30, rows along +x


def _headland(width_m: float) -> Headland:
    return Headland(END, 0.8, 0.0, width_m)


def _u_turn(shift_m: float, start_in: float = 1.0, goal_in: float = 1.0) -> tuple[Pose2D, Pose2D]:
    return Pose2D(END + start_in, 0.8, 0.0), Pose2D(END + goal_in, 0.8 + shift_m, math.pi)


def _swept(m: Manoeuvre, step_rad: float = math.radians(0.1)) -> np.ndarray:
    """The footprint corners along the manoeuvre, sampled independently (finer spins)."""
    poses = np.concatenate([s.poses(0.01, step_rad) for s in m.segments])
    return footprint_corners(poses, CFG.footprint)


def test_robot_geometry_known_answers() -> None:
    assert CFG.footprint == pytest.approx((1.01, 0.66))
    assert CFG.footprint == pytest.approx(LoopConfig().footprint_m)  # the simulator's collision footprint
    lock_2wd = 0.29 + 0.75 / math.tan(math.radians(30.0))
    lock_4wd = 0.29 + 0.375 / math.tan(math.radians(30.0))  # both axles steer: half the L / tan(delta) part
    assert CFG.radius_m(SteeringMode.TWO_WD) == pytest.approx(1.1 * lock_2wd)
    assert CFG.radius_m(SteeringMode.FOUR_WD) == pytest.approx(1.1 * lock_4wd)
    assert lock_2wd == pytest.approx(1.589, abs=1e-3)
    assert lock_4wd == pytest.approx(0.940, abs=1e-3)
    assert CFG.spin_radius_m == pytest.approx(0.5 * math.hypot(1.01, 0.66))


@pytest.mark.parametrize("a", list(SteeringMode))
@pytest.mark.parametrize("b", list(SteeringMode))
def test_mode_change_times_are_the_vehicles(a: SteeringMode, b: SteeringMode) -> None:
    pulses = transition_pulses(a, b)
    m = ModeConfig()
    expected = 0.0 if a is b else len(pulses) * m.pulse_gap_s + m.securetime_s
    assert mode_change_s(a, b) == pytest.approx(expected)
    assert mode_change_s(SteeringMode.TWO_WD, SteeringMode.CIRC) == pytest.approx(7.0)


@pytest.mark.parametrize("mode", ["2wd", "4wd"])
def test_semicircle_u_turn_reaches_its_radius_plus_the_footprint(mode: str) -> None:
    r = CFG.radius_m(SteeringMode(mode))
    start, goal = _u_turn(2.0 * r)
    m = plan_turn(mode, start, goal, _headland(10.0))
    assert [s.mode for s in m.segments] == [SteeringMode(mode)]
    assert m.segments[0].path is not None
    assert m.segments[0].path.word in ("LSL", "LRL", "LSR", "RSL")
    assert m.segments[0].distance_m == pytest.approx(math.pi * r, abs=1e-6)
    # the farthest corner: max over the heading of (r + W/2) sin + (L/2) cos
    reach = 1.0 + math.hypot(r + HW, HL)
    assert m.headland_needed_m == pytest.approx(reach + CFG.margin_m + 1e-3, abs=2e-4)
    assert m.mode_changes == (0 if mode == "2wd" else 2)
    drive = math.pi * r / CFG.speed_mps
    stops = 0.0 if mode == "2wd" else 2 * 2 * CFG.speed_mps / (2 * CFG.accel_mps2)
    changes = 0.0 if mode == "2wd" else 2 * 6.0
    assert m.time_s == pytest.approx(drive + stops + changes)


def test_a_spin_in_place_sweeps_half_the_diagonal() -> None:
    start = Pose2D(END + 1.0, 0.8, 0.0)
    m = plan_turn("spin-drive-spin", start, Pose2D(END + 1.0, 0.8, math.pi), _headland(10.0))
    assert [s.mode for s in m.segments] == [SteeringMode.CIRC]
    assert abs(m.segments[0].spin_rad) == pytest.approx(math.pi)
    assert m.headland_needed_m == pytest.approx(1.0 + CFG.spin_radius_m + CFG.margin_m + 1e-3, abs=1e-4)
    assert m.mode_changes == 2
    spin = math.pi / CFG.rotation_speed_radps
    ramps = (CFG.speed_mps + CFG.rotation_speed_radps * CFG.rim_radius_m) / (2 * CFG.accel_mps2) * 2
    assert m.time_s == pytest.approx(spin + ramps + 2 * 7.0)


def test_straight_ahead_is_one_2wd_path_without_stops() -> None:
    m = choose_turn(Pose2D(END + 0.6, 0.8, 0.0), Pose2D(END + 2.6, 0.8, 0.0), _headland(4.0))
    assert m.name == "2wd"
    assert m.mode_changes == 0
    assert m.time_s == pytest.approx(2.0 / CFG.speed_mps)


def test_2_5_m_rows_turn_in_a_4_m_headland_with_4wd_and_in_3_m_by_spinning() -> None:
    start, goal = _u_turn(0.9)  # the two faces of one 2.5 m alley, 1 m into the headland
    wide = choose_turn(start, goal, _headland(8.0))
    assert wide.name == "2wd"  # no stop: the fastest when it fits
    four = choose_turn(start, goal, _headland(4.0))
    assert four.name == "4wd"
    assert four.headland_needed_m <= 4.0
    three = choose_turn(start, goal, _headland(3.0))
    assert three.name in ("spin-crab", "spin-drive-spin")
    assert {s.mode for s in three.segments} & {SteeringMode.CIRC}
    assert three.headland_needed_m <= 3.0
    assert wide.time_s < four.time_s < three.time_s
    # the 2wd bulb turn needs more than 5 m
    assert plan_turn("2wd", start, goal, _headland(4.0)).headland_needed_m > 5.0


def test_next_alley_in_a_4_m_headland_is_a_2wd_turn() -> None:
    m = choose_turn(*_u_turn(3.35), _headland(4.0))
    assert m.name == "2wd"


def test_too_narrow_a_headland_is_refused_with_every_candidates_need() -> None:
    start, goal = _u_turn(0.9)
    with pytest.raises(ConfigError, match=r"no headland turn fits a 1\.50 m headland") as info:
        choose_turn(start, goal, _headland(1.5))
    for name in MANOEUVRES:
        assert f"{name} needs" in str(info.value)
    only_car = TurnPlannerConfig(manoeuvres=("2wd",))
    with pytest.raises(ConfigError, match="2wd needs"):
        choose_turn(start, goal, _headland(4.0), config=only_car)


def test_a_turn_that_would_sweep_back_among_the_rows_is_refused() -> None:
    start = Pose2D(END - 1.0, 0.8, math.pi / 2)  # among the rows, across them: nothing may turn there
    with pytest.raises(ConfigError, match="back among the rows"):
        choose_turn(start, Pose2D(END + 1.0, 1.7, math.pi), _headland(6.0))


def test_lead_in_and_out_keep_the_turning_part_beyond_the_row_end() -> None:
    start, goal = _u_turn(0.9, start_in=0.1, goal_in=0.1)
    m = choose_turn(start, goal, _headland(3.0))
    assert m.segments[0].mode is SteeringMode.TWO_WD
    assert m.segments[0].kind == "path"
    assert m.behind_row_end_m <= 1e-9


def test_bad_input_is_refused() -> None:
    with pytest.raises(ConfigError, match="width_m"):
        Headland(0.0, 0.0, 0.0, -1.0)
    with pytest.raises(ConfigError, match="out_rad"):
        Headland(0.0, 0.0, math.nan, 3.0)
    with pytest.raises(ConfigError, match="manoeuvres"):
        TurnPlannerConfig(manoeuvres=("fly",))
    with pytest.raises(ConfigError, match="manoeuvres"):
        TurnPlannerConfig(manoeuvres=())
    with pytest.raises(ConfigError, match="speed_mps"):
        TurnPlannerConfig(speed_mps=0.0)
    with pytest.raises(ConfigError, match="turn_radius_factor"):
        TurnPlannerConfig(turn_radius_factor=0.5)
    with pytest.raises(ConfigError, match="footprint_m"):
        TurnPlannerConfig(footprint_m=(1.0, -0.5))
    start, goal = _u_turn(0.9)
    with pytest.raises(InputError, match="start pose must be finite"):
        choose_turn(Pose2D(math.nan, 0.0, 0.0), goal, _headland(4.0))
    with pytest.raises(ConfigError, match="mode"):
        choose_turn(start, goal, _headland(4.0), mode=SteeringMode.CIRC)
    with pytest.raises(ConfigError, match="headland"):
        choose_turn(start, goal, 4.0)  # type: ignore[arg-type]


@settings(max_examples=40, deadline=None)
@given(st.floats(0.0, 1.5), st.floats(0.0, 2.0), st.floats(0.5, 4.0), st.sampled_from([-1.0, 1.0]),
       st.floats(1.0, 8.0), st.floats(-math.pi, math.pi), st.floats(-100.0, 100.0), st.floats(-100.0, 100.0))
def test_the_chosen_footprint_never_crosses_the_headland_line(start_in: float, goal_in: float, shift: float,
                                                              side: float, width: float, theta: float,
                                                              ox: float, oy: float) -> None:
    c, s = math.cos(theta), math.sin(theta)

    def move(x: float, y: float, yaw: float) -> Pose2D:
        return Pose2D(ox + c * x - s * y, oy + s * x + c * y, yaw + theta)

    start = move(start_in, 0.0, 0.0)
    goal = move(goal_in, side * shift, math.pi)
    headland = Headland(ox, oy, theta, width)
    fits = [m for _, m, why in turn_options(start, goal, headland) if m is not None and not why]
    assume(fits)
    m = choose_turn(start, goal, headland)
    assert m.time_s == min(f.time_s for f in fits)
    assert float(np.max(headland.beyond_m(_swept(m)))) <= width - CFG.margin_m + 1e-9
    # the manoeuvre is continuous from the start to the goal
    ends = [(m.segments[0].start.x_m, m.segments[0].start.y_m)] + [(g.end.x_m, g.end.y_m) for g in m.segments]
    starts = [(start.x_m, start.y_m)] + [(g.start.x_m, g.start.y_m) for g in m.segments]
    assert np.allclose(ends[:-1], starts[1:], atol=1e-6)
    assert ends[0] == pytest.approx((start.x_m, start.y_m), abs=1e-9)
    assert ends[-1] == pytest.approx((goal.x_m, goal.y_m), abs=1e-6)
    last = m.segments[-1]
    last_yaw = last.end.yaw_rad if last.path is None else float(last.path.points[-1, 2])
    assert math.cos(last_yaw - goal.yaw_rad) == pytest.approx(1.0, abs=1e-9)
    # the same turn in the unrotated frame: the same choice and time (unless a need or a time is on a tie)
    options = [o for _, o, _ in turn_options(start, goal, headland) if o is not None]
    clear = all(abs(o.headland_needed_m - width) > 1e-6 for o in options) and all(
        abs(f.time_s - m.time_s) > 1e-6 for f in fits if f is not m)
    if clear:
        same = choose_turn(Pose2D(start_in, 0.0, 0.0), Pose2D(goal_in, side * shift, math.pi),
                           Headland(0.0, 0.0, 0.0, width))
        assert same.name == m.name
        assert same.time_s == pytest.approx(m.time_s, rel=1e-6)


def test_following_in_4wd_makes_the_4wd_turn_free_of_mode_changes() -> None:
    start, goal = _u_turn(0.9, start_in=0.2, goal_in=0.2)  # lead-in and lead-out, driven in the rows' mode
    m = plan_turn("4wd", start, goal, _headland(6.0), mode=SteeringMode.FOUR_WD)
    assert {s.mode for s in m.segments} == {SteeringMode.FOUR_WD}
    assert m.mode_changes == 0
    assert plan_turn("2wd", start, goal, _headland(6.0), mode=SteeringMode.FOUR_WD).mode_changes == 2
