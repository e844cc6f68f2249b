"""The three parts of a tracking step, each on its own: the law, the re-acquisition gate, the gap recovery."""

from __future__ import annotations

import math

import pytest

from vinerow.control.tracking import (
    GapConfig,
    GapRecovery,
    ReacquireConfig,
    ReacquisitionGate,
    TrackingConfig,
    TrackingLaw,
    TrackingLawConfig,
)
from vinerow.errors import ConfigError

KAPPA_MAX = TrackingConfig().max_curvature_per_m


def test_the_config_nests_the_parts_with_the_thesis_robot() -> None:
    c = TrackingConfig()
    assert (c.law.k_psi_per_m, c.law.k_e_per_m, c.law.k_i_per_m2) == (4.0, 1.5, 0.1)
    assert (c.reacquire.after_m, c.reacquire.probation_m) == (0.1, 0.3)
    assert (c.gaps.search_after_m, c.gaps.recover_gain) == (3.4, 1.0)
    assert (c.geometry.wheelbase_m, c.geometry.track_m, c.geometry.steering_angle_deg) == (0.75, 0.58, 30.0)
    assert c.max_curvature_per_m == pytest.approx(1 / 1.589, abs=1e-3)
    assert TrackingConfig(mode="4wd").max_curvature_per_m == pytest.approx(1 / 0.940, abs=1e-3)


# --- the law ------------------------------------------------------------------------------------


def test_law_on_the_line_is_straight_and_steers_back_towards_it() -> None:
    law = TrackingLaw(TrackingLawConfig(k_i_per_m2=0.0), KAPPA_MAX)
    assert law.curvature(0.0, 0.0) == (0.0, False)
    kappa, _ = law.curvature(0.05, 0.0)  # 5 cm left of the line: turn right
    assert kappa < 0
    kappa, _ = law.curvature(0.0, math.radians(5.0))  # nose 5 deg left: turn right
    assert kappa == pytest.approx(-4.0 * math.sin(math.radians(5.0)))


def test_law_saturates_at_the_steering_lock_and_then_does_not_integrate() -> None:
    law = TrackingLaw(TrackingLawConfig(), KAPPA_MAX)
    kappa, saturated = law.curvature(1.0, 0.0)
    assert saturated
    assert kappa == -KAPPA_MAX
    law.integrate(0.01, 0.5, 0.1, saturated=True)
    assert law.integral_m2 == 0.0
    law.integrate(0.01, 0.5, 0.1, saturated=False)
    assert law.integral_m2 == pytest.approx(0.0005)
    law.integrate(0.2, 0.5, 0.1, saturated=False)  # outside the 5 cm band: no windup
    assert law.integral_m2 == pytest.approx(0.0005)
    law.reset()
    assert law.integral_m2 == 0.0


def test_law_predicts_over_the_latency_and_scales_the_gains_at_speed() -> None:
    law = TrackingLaw(TrackingLawConfig(latency_s=0.1), KAPPA_MAX)
    e, psi = law.predict(0.0, 0.0, 0.2, 0.5)
    assert psi == pytest.approx(0.02)
    assert e == pytest.approx(0.5 * math.sin(0.01) * 0.1)
    assert law.bandwidth_scale(0.5) == 1.0  # 0.5 m/s * 4 /m = 2 rad/s < 3
    assert law.bandwidth_scale(1.0) == pytest.approx(0.75)


@pytest.mark.parametrize("bad", [{"k_psi_per_m": 0.0}, {"latency_s": -0.1}, {"max_approach_deg": 90.0},
                                 {"integral_band_m": math.nan}])
def test_law_config_refuses_bad_values(bad: dict[str, float]) -> None:
    with pytest.raises(ConfigError, match="TrackingLawConfig"):
        TrackingLawConfig(**bad)


# --- the re-acquisition gate --------------------------------------------------------------------


def _gate() -> ReacquisitionGate:
    return ReacquisitionGate(ReacquireConfig(), d_des_m=0.6, side_sign=1.0)


def test_gate_holds_an_agreeing_face_for_the_probation_then_passes_it() -> None:
    gate = _gate()
    cand = ("raw", 0.62, 1.0, 0.0)
    passed = []
    for _ in range(10):  # 0.05 m of travel a frame
        out, why, agreed = gate.screen(cand, (0.62, 1.0), 0.0, 0.0, 1.0, 0.05)
        assert agreed
        passed.append(out is not None)
        if out is None:
            assert why.startswith("re-acquiring the face")
    assert passed.index(True) == 5  # 6 x 0.05 m = 0.3 m of agreement
    gate.reset()
    assert not gate.active


def test_gate_refuses_a_plane_off_the_dead_reckoning_and_restarts() -> None:
    gate = _gate()
    out, why, agreed = gate.screen(("raw", 0.9, 20.0, 0.0), (0.9, 20.0), 0.0, 0.0, 2.0, 0.05)
    assert out is None
    assert not agreed
    assert "disagrees with dead reckoning" in why
    assert gate.probation_m == 0.0
    # a window that grows with the blind distance: 0.10 m + 0.08 m per blind metre
    assert gate.disagrees(0.6 + 0.25, 0.0, 0.0, 0.0, 2.0) == ""
    assert gate.disagrees(0.6 + 0.27, 0.0, 0.0, 0.0, 2.0) != ""


def test_gate_takes_a_closer_parallel_face_at_once_and_checks_consistency() -> None:
    gate = _gate()
    out, why, agreed = gate.screen(("raw", 0.45, 0.0, 0.0), (0.45, 0.0), 0.0, 0.0, 1.0, 0.05)
    assert out == ("raw", 0.45, 0.0, 0.0)
    assert why == ""
    assert agreed
    gate = _gate()
    gate.screen(("raw", 0.62, 0.0, 0.0), (0.62, 0.0), 0.0, 0.0, 1.0, 0.05)  # the anchor: e = 0.02 m
    assert gate.anchor == pytest.approx((0.02, 0.0))
    assert "re-acquisition restarts" in gate.disagrees(0.70, 0.0, 0.0, 0.0, 1.0)  # 8 cm off the anchor
    gate.carry_command(0.5, 0.0, 0.1)
    gate.carry_odometry(0.05, 0.0, 0.0)
    assert gate.anchor == pytest.approx((0.02, 0.0))  # straight along the wall: the anchor does not move


# --- the gap recovery and search ----------------------------------------------------------------


def test_recovery_starts_after_a_gap_ramps_with_the_offset_and_ends() -> None:
    rec = GapRecovery(GapConfig(recover_gain=2.0))
    rec.measured(True, 0.2, 0.05)  # a short blind stretch: no recovery
    assert rec.gain(0.1) == 1.0
    rec.measured(True, 1.0, 0.05)
    assert rec.gain(0.1) == 2.0
    assert rec.gain(0.04) == pytest.approx(1.5)
    assert rec.gain(0.0) == 1.0
    rec.measured(True, 0.0, 2.9)
    rec.settle(0.1)
    assert rec.remaining_m is not None
    rec.measured(True, 0.0, 0.2)
    rec.settle(0.1)  # 3 m used up
    assert rec.remaining_m is None
    assert GapRecovery(GapConfig()).gain(0.5) == 1.0  # off by default


def test_search_moves_the_line_away_only_when_blind_longer_than_a_gap() -> None:
    rec = GapRecovery(GapConfig())
    assert rec.search(3.0) == 0.0
    assert rec.search(3.9) == pytest.approx(0.15)
    assert rec.search(10.0) == 0.3
    rec.measured(True, 10.0, 0.05)
    assert rec.search_m == 0.0
    assert GapRecovery(GapConfig(search_after_m=None)).search(10.0) == 0.0


@pytest.mark.parametrize("bad", [{"growth": -0.1}, {"after_m": 0.0}, {"window_deg": math.inf}])
def test_gate_config_refuses_bad_values(bad: dict[str, float]) -> None:
    with pytest.raises(ConfigError, match="ReacquireConfig"):
        ReacquireConfig(**bad)


def test_reacquire_after_none_is_no_gate_and_zero_is_refused() -> None:
    assert ReacquireConfig(after_m=None).after_m is None
    with pytest.raises(ConfigError, match=r"ReacquireConfig\.after_m"):
        ReacquireConfig(after_m=0.0)


def test_the_mission_switches_the_reacquisition_gate_off() -> None:
    from vinerow.control.plan import BlockPlan
    from vinerow.control.rows import Mission, MissionConfig
    from vinerow.estimation.localisation import RowAnchoring

    mission = Mission(MissionConfig(plan=BlockPlan(rows=1, spacing_m=2.5, headland_m=6.0)), RowAnchoring())
    assert mission.tracker.config.reacquire.after_m is None
    assert TrackingConfig().reacquire.after_m == 0.1  # a single row keeps the gate
