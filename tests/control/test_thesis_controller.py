"""The B.4 hysteresis controller against a literal transcription of the listing."""

# ruff: noqa: SIM108 - the Listing class keeps the thesis's if-tree shape on purpose

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from support import wall
from vinerow.config import CameraMount
from vinerow.control.interface import ControlInputs
from vinerow.control.safety import SafetyConfig
from vinerow.control.thesis import ThesisController, ThesisControllerConfig, nx_from_heading
from vinerow.errors import ConfigError, InputError
from vinerow.geometry import Transform, wall_from_plane
from vinerow.records import Decision, Plane, RowEstimate


class Listing:
    """B.4 lines 99-160 transcribed literally (globals -> attributes), returning the method name."""

    def __init__(self) -> None:
        self.d_flg = False
        self.nx_flg = False

    def callback(self, d: float, nx: float) -> str:
        d_des, d_in, d_out, nx_des, nx_in, nx_out = 0.6, 0.05, 0.1, 0, 0.05, 0.15
        if abs(nx - nx_des) < nx_out:
            if abs(nx - nx_des) < nx_in:
                if not self.nx_flg:
                    self.nx_flg = True
                if abs(d - d_des) < d_out:
                    if abs(d - d_des) < d_in:
                        if self.d_flg:
                            vel_msg = "goStraight"
                        else:
                            self.d_flg = True
                            vel_msg = "goStraight"
                    else:
                        if self.d_flg:
                            vel_msg = "goStraight"
                        else:
                            if d < d_des - d_in:
                                vel_msg = "goFurther"
                            else:
                                vel_msg = "goCloser"
                else:
                    self.d_flg = False
                    if d < d_des - d_out:
                        vel_msg = "goFurther"
                    else:
                        vel_msg = "goCloser"
            else:
                if self.nx_flg:
                    if abs(d - d_des) < d_out:
                        if abs(d - d_des) < d_in:
                            if self.d_flg:
                                vel_msg = "goStraight"
                            else:
                                self.d_flg = True
                                vel_msg = "goStraight"
                        else:
                            if self.d_flg:
                                vel_msg = "goStraight"
                            else:
                                if d < d_des - d_in:
                                    vel_msg = "goFurther"
                                else:
                                    vel_msg = "goCloser"
                    else:
                        self.d_flg = False
                        if d < d_des - d_out:
                            vel_msg = "goFurther"
                        else:
                            vel_msg = "goCloser"
                else:
                    if nx < 0:
                        vel_msg = "rightRot"
                    else:
                        vel_msg = "leftRot"
        else:
            self.nx_flg = False
            if nx < 0:
                vel_msg = "rightRot"
            else:
                vel_msg = "leftRot"
        return vel_msg


GRID_D = np.round(np.arange(0.40, 0.801, 0.0125), 4)
GRID_NX = np.round(np.arange(-0.2, 0.201, 0.0125), 4)


@pytest.mark.parametrize("faithful", [True, False])
def test_decisions_match_the_listing_over_a_grid_in_sequence(faithful: bool) -> None:
    """Walk the (d, nx) grid in a snake so the flags are exercised in every state."""
    ctl = ThesisController(ThesisControllerConfig(faithful=faithful))
    ref = Listing()
    pairs = [(d, nx) for i, d in enumerate(GRID_D) for nx in (GRID_NX if i % 2 == 0 else GRID_NX[::-1])]
    pairs += pairs[::-1]
    for d, nx in pairs:
        decision, _ = ctl.decide(float(d), float(nx))
        assert decision.value == ref.callback(float(d), float(nx)), (d, nx)
        assert (ctl.d_flg, ctl.nx_flg) == (ref.d_flg, ref.nx_flg)


@settings(max_examples=80, derandomize=True, deadline=None)
@given(st.lists(st.tuples(st.floats(0.3, 1.0), st.floats(-0.3, 0.3)), min_size=1, max_size=60))
def test_decisions_match_the_listing_on_random_sequences(seq: list[tuple[float, float]]) -> None:
    ctl, ref = ThesisController(), Listing()
    for d, nx in seq:
        assert ctl.decide(d, nx)[0].value == ref.callback(d, nx)


def test_commands_are_the_motion_commands_methods() -> None:
    ctl = ThesisController()
    cases = {
        (0.6, 0.0): (0.2, 0.0, 0.0),  # goStraight
        (0.4, 0.0): (0.0, 0.2, 0.0),  # goFurther
        (0.8, 0.0): (0.0, -0.2, 0.0),  # goCloser
        (0.6, -0.3): (0.0, 0.0, -0.2),  # rightRot
        (0.6, 0.3): (0.0, 0.0, 0.2),  # leftRot
    }
    for i, ((d, nx), expected) in enumerate(cases.items()):
        heading = -math.degrees(math.asin(nx))
        out = ctl.step(ControlInputs(None, wall(d, heading), 0.1 * i))
        c = out.command
        assert (c.vx_mps, c.vy_mps, c.wz_radps) == pytest.approx(expected), (d, nx, out.reason)
        # one field per command: a fresh Twist each callback (B.4 line 68), nothing carried over
        assert sum(v != 0 for v in (c.vx_mps, c.vy_mps, c.wz_radps)) == 1


def test_nx_from_heading_matches_geometry_for_the_default_mount() -> None:
    cam_to_base = Transform.from_mount(CameraMount())
    t = np.array(CameraMount().translation_m)
    for psi_deg in (-20.0, -5.0, 0.0, 3.0, 12.0):
        psi = math.radians(psi_deg)
        n_away_base = np.array([-math.sin(psi), -math.cos(psi), 0.0])  # robot yawed psi from a wall on its right
        n_away_cam = cam_to_base.rotation.inv().apply(n_away_base)
        plane = Plane(normal=-n_away_cam, offset_m=0.6 - float(n_away_base @ t), inliers=1000, points=1000, rms_m=0.0)
        w = wall_from_plane(plane, cam_to_base, 0.0)
        assert w.heading_deg == pytest.approx(psi_deg, abs=1e-9)  # heading = yaw relative to the wall
        assert w.nx == pytest.approx(nx_from_heading(w.heading_deg), abs=1e-12)
        assert w.distance_m == pytest.approx(0.6, abs=1e-12)
        # nose turned away from the wall (psi > 0): nx < 0 and B.4 turns right, back towards it
        if psi_deg > 1:
            assert ThesisController().decide(0.6, w.nx)[0] is Decision.RIGHT_ROT


def test_rotation_sign_fix_for_nonzero_nx_des() -> None:
    cfg = dict(nx_des=0.1)
    fixed = ThesisController(ThesisControllerConfig(**cfg))
    faithful = ThesisController(ThesisControllerConfig(faithful=True, **cfg))
    # nx = 0.04 is 0.06 below nx_des (between nx_in and nx_out, nx_flg clear): turn right to raise nx
    assert fixed.decide(0.6, 0.04)[0] is Decision.RIGHT_ROT
    assert faithful.decide(0.6, 0.04)[0] is Decision.LEFT_ROT  # listing: sign of nx, turns the wrong way


def test_uses_filtered_estimate_when_measured() -> None:
    ctl = ThesisController()
    est = RowEstimate(stamp_s=0.0, distance_m=0.8, heading_deg=0.0)
    out = ctl.step(ControlInputs(est, wall(0.6, 0.0), 0.0))
    assert out.decision is Decision.GO_CLOSER
    assert "filtered" in out.reason


def test_distance_source_thesis_uses_p_base() -> None:
    ctl = ThesisController(ThesisControllerConfig(distance_source="thesis"))
    out = ctl.step(ControlInputs(None, wall(0.6, 0.0), 0.0))  # |p_base| = 0.92 m > 0.6: the listing always goes closer
    assert out.decision is Decision.GO_CLOSER


def test_no_measurement_slows_then_stops_after_the_blind_distance() -> None:
    ctl = ThesisController(ThesisControllerConfig(safety=SafetyConfig(max_blind_distance_m=0.5)))
    assert ctl.step(ControlInputs(None, None, 0.0)).decision is Decision.STOP  # nothing seen yet: do not start blind
    ctl.step(ControlInputs(None, wall(0.6, 0.0), 0.1))
    t, decisions = 0.1, []
    for _ in range(200):
        t += 1 / 30
        out = ctl.step(ControlInputs(RowEstimate(stamp_s=t, distance_m=0.6, heading_deg=0.0, measured=False), None, t))
        decisions.append(out.decision)
        assert out.command.vx_mps <= 0.1 + 1e-12
    assert decisions[0] is Decision.SLOW
    assert decisions[-1] is Decision.STOP
    assert "lost row" in out.reason
    # blind distance 0.5 m at 0.1 m/s: stops after about 5 s
    first_stop = decisions.index(Decision.STOP)
    assert 4.5 < first_stop / 30 < 5.5


@pytest.mark.parametrize(
    ("d", "h", "decision", "text"),
    [
        (0.2, 0.0, Decision.STOP, "too close"),
        (0.6, 70.0, Decision.SLOW, "across the row"),
        (0.6, -95.0, Decision.SLOW, "across the row"),
        (5.0, 0.0, Decision.SLOW, "absurd"),
    ],
)
def test_dangerous_and_absurd_walls(d: float, h: float, decision: Decision, text: str) -> None:
    ctl = ThesisController()
    ctl.step(ControlInputs(None, wall(0.6, 0.0), 0.0))
    for k in range(3):  # a too-close wall must persist for SafetyConfig.too_close_frames frames
        out = ctl.step(ControlInputs(None, wall(d, h), 0.1 + k / 30))
    assert out.decision is decision
    assert text in out.reason


def test_time_backwards_and_bad_config() -> None:
    ctl = ThesisController()
    ctl.step(ControlInputs(None, wall(0.6, 0.0), 1.0))
    with pytest.raises(InputError):
        ctl.step(ControlInputs(None, wall(0.6, 0.0), 0.5))
    with pytest.raises(InputError):
        ctl.step(ControlInputs(None, None, math.nan))
    for bad in (dict(d_in_m=0.2), dict(nx_in=-1.0), dict(distance_source="x"), dict(nx_des=2.0)):
        with pytest.raises(ConfigError):
            ThesisControllerConfig(**bad)  # type: ignore[arg-type]


@settings(max_examples=60, derandomize=True, deadline=None)
@given(
    st.lists(
        st.one_of(st.none(), st.tuples(st.floats(0.0, 6.0), st.floats(-89.0, 89.0))), min_size=1, max_size=50
    )
)
def test_commands_are_bounded_and_finite(seq) -> None:
    ctl = ThesisController()
    for i, m in enumerate(seq):
        out = ctl.step(ControlInputs(None, None if m is None else wall(m[0], m[1]), i / 30))
        c = out.command
        assert all(math.isfinite(v) for v in (c.vx_mps, c.vy_mps, c.wz_radps))
        assert abs(c.vx_mps) <= 0.2
        assert abs(c.vy_mps) <= 0.2
        assert abs(c.wz_radps) <= 0.2
