"""The B.1 wall follower: the eight cases, the listing's speeds, its signs, and a small closed loop."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from vinerow.control.wallfollow import WallFollower, WallFollowerConfig, classify
from vinerow.errors import ConfigError, InputError
from vinerow.perception.laser import LaserRegions
from vinerow.pipeline import LaserWallFollower
from vinerow.records import Decision


def listing_state(front: float, fleft: float, fright: float, d: float = 1.5) -> int | None:
    """B.1 lines 56-82 transcribed: the state each case selects (None: unknown case)."""
    if front > d and fleft > d and fright > d:
        return 0
    elif front < d and fleft > d and fright > d:
        return 1
    elif front > d and fleft > d and fright < d:
        return 2
    elif front > d and fleft < d and fright > d:
        return 0
    elif front < d and fleft > d and fright < d:  # noqa: SIM114 - kept case by case as the listing
        return 1
    elif front < d and fleft < d and fright > d:  # noqa: SIM114
        return 1
    elif front < d and fleft < d and fright < d:
        return 1
    elif front > d and fleft < d and fright < d:
        return 0
    return None


@pytest.mark.parametrize(("front", "fleft", "fright"), list(itertools.product((0.5, 1.5, 3.0, 10.0), repeat=3)))
def test_cases_match_the_listing(front: float, fleft: float, fright: float) -> None:
    state, _ = classify(LaserRegions(10.0, fright, front, fleft, 10.0), 1.5)
    assert state == listing_state(front, fleft, fright)


def test_unknown_case_keeps_the_state_and_speeds_are_the_listing() -> None:
    wf = WallFollower(WallFollowerConfig(faithful=True))
    wf.update_regions(LaserRegions(10, 1.0, 3.0, 3.0, 10), 0.0)  # case 3
    out = wf.command(0.0)
    assert wf.state == 2
    assert (out.command.vx_mps, out.command.wz_radps) == (0.3, 0.0)
    wf.update_regions(LaserRegions(10, 1.5, 3.0, 3.0, 10), 0.05)  # fright exactly d: unknown case
    assert wf.state == 2
    assert wf.case == "unknown case"
    wf.update_regions(LaserRegions(10, 3.0, 3.0, 3.0, 10), 0.1)  # case 1
    out = wf.command(0.1)
    assert (out.command.vx_mps, out.command.wz_radps) == (0.2, 0.3)  # B.1 lines 86-87
    wf.update_regions(LaserRegions(10, 3.0, 1.0, 3.0, 10), 0.15)  # case 2
    out = wf.command(0.15)
    assert (out.command.vx_mps, out.command.wz_radps) == (0.0, -0.3)  # B.1 line 92


def test_default_signs_follow_rep103() -> None:
    wf = WallFollower()
    wf.update_regions(LaserRegions(10, 3.0, 3.0, 3.0, 10), 0.0)
    assert wf.command(0.0).command.wz_radps == -0.3  # find wall: curve right, towards the wall
    wf.update_regions(LaserRegions(10, 3.0, 1.0, 3.0, 10), 0.05)
    out = wf.command(0.05)
    assert out.command.wz_radps == 0.3  # turn left really turns left
    assert out.decision is Decision.LEFT_ROT


def test_stops_without_scans_and_refuses_bad_input() -> None:
    wf = WallFollower()
    assert wf.command(0.0).decision is Decision.STOP
    wf.update_regions(LaserRegions(10, 1.0, 3.0, 3.0, 10), 0.1)
    assert wf.command(0.2).decision is Decision.GO_STRAIGHT
    out = wf.command(1.0)
    assert out.decision is Decision.STOP
    assert "no laser scan" in out.reason
    with pytest.raises(InputError):
        wf.command(0.5)
    with pytest.raises(InputError):
        wf.update_regions(LaserRegions(10, math.nan, 3.0, 3.0, 10), 2.0)
    with pytest.raises(ConfigError):
        WallFollowerConfig(d_m=0.0)
    assert WallFollower().period_s == pytest.approx(0.05)


def _scan(x: float, y: float, yaw: float, wall_y: float) -> np.ndarray:
    """720 beams over 180 degrees (right to left) against the line y = wall_y (on the robot's right)."""
    angles = yaw + np.linspace(-math.pi / 2, math.pi / 2, 720)
    dy = np.sin(angles)
    with np.errstate(divide="ignore"):
        t = (wall_y - y) / dy
    return np.where((t > 0) & np.isfinite(t), t, np.inf)


@pytest.mark.parametrize("faithful", [False, True])
def test_closed_loop_along_a_wall_on_the_right(faithful: bool) -> None:
    """Differential-drive kinematics in REP 103: the default follows the wall, the listing's signs leave it."""
    lw = LaserWallFollower(WallFollowerConfig(faithful=faithful))
    x, y, yaw, dt = 0.0, 0.0, 0.0, 0.05
    dists = []
    for k in range(1200):  # 60 s at 20 Hz
        out = lw.process_scan(_scan(x, y, yaw, -2.0), k * dt)  # starts 2 m from the wall: must find it
        x += out.command.vx_mps * math.cos(yaw) * dt
        y += out.command.vx_mps * math.sin(yaw) * dt
        yaw += out.command.wz_radps * dt
        dists.append(y + 2.0)
    tail = np.array(dists[200:])
    if faithful:
        assert tail.min() > 1.6  # circles away from the wall: mirrored on a REP 103 robot
    else:
        assert tail.min() > 0.3
        assert tail.max() < 1.6
        assert x > 8.0
