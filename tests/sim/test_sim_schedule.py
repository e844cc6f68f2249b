"""The multi-rate schedule of the closed loop and the ROS simulator: due ticks, counts, no drift, bad rates."""

from __future__ import annotations

import math
from fractions import Fraction

import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from vinerow.errors import SimulationError
from vinerow.sim.schedule import MultiRateSchedule

RATES = st.sampled_from([1.0, 2.5, 7.0, 10.0, 15.0, 20.0, 29.97, 30.0, 33.3, 60.0, 100.0])
PHYSICS = st.sampled_from([50.0, 100.0, 200.0, 250.0, 1000.0])


def ticks_run(schedule: MultiRateSchedule, name: str, ticks: int) -> list[int]:
    return [n for n in range(ticks) if schedule.runs(name, n)]


def test_thesis_rates_at_100_hz_physics() -> None:
    s = MultiRateSchedule(100.0, {"camera": 30.0, "arbiter": 10.0})
    assert ticks_run(s, "camera", 21) == [0, 4, 7, 10, 14, 17, 20]  # first tick at or after k / 30 s
    assert ticks_run(s, "arbiter", 31) == [0, 10, 20, 30]
    assert s.due(0) == ("camera", "arbiter")
    assert s.due(10) == ("camera", "arbiter")
    assert s.due(4) == ("camera",)
    assert s.due(5) == ()
    assert s.count("camera", 100) == 30  # one simulated second
    assert s.count("camera", 0) == 0


@given(physics=PHYSICS, rate=RATES, ticks=st.integers(1, 5000))
def test_runs_are_floor_consistent_and_never_early(physics: float, rate: float, ticks: int) -> None:
    assume(rate <= physics)
    s = MultiRateSchedule(physics, {"task": rate})
    runs = ticks_run(s, "task", ticks)
    ratio = Fraction(rate).limit_denominator(10**6) / Fraction(physics).limit_denominator(10**6)
    # as many runs as due times k / rate in [0, (ticks - 1) / physics], no drift however long the run
    assert len(runs) == math.floor((ticks - 1) * ratio) + 1 == s.count("task", ticks)
    # the k-th run is on the first tick at or after its due time k / rate
    for k, n in enumerate(runs):
        assert n * ratio >= k
        assert n == 0 or (n - 1) * ratio < k
    assert len(set(runs)) == len(runs)  # never twice in a tick


@given(rate=RATES, ticks=st.integers(1, 500))
def test_a_task_faster_than_the_physics_runs_every_tick(rate: float, ticks: int) -> None:
    s = MultiRateSchedule(rate / 2.0, {"fast": rate})
    assert ticks_run(s, "fast", ticks) == list(range(ticks))
    assert s.count("fast", ticks) == ticks


def test_the_schedule_is_pure() -> None:
    s = MultiRateSchedule(100.0, {"camera": 30.0})
    first = [s.runs("camera", n) for n in range(50)]
    assert [s.runs("camera", n) for n in reversed(range(50))] == first[::-1]


@pytest.mark.parametrize(("physics", "rates"), [
    (0.0, {"camera": 30.0}), (-1.0, {"camera": 30.0}), (math.nan, {"camera": 30.0}),
    (100.0, {"camera": 0.0}), (100.0, {"camera": math.inf}), (100.0, {"camera": True}),
])
def test_bad_rates_are_refused(physics: float, rates: dict[str, float]) -> None:
    with pytest.raises(SimulationError):
        MultiRateSchedule(physics, rates)
