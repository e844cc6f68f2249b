"""The simulated wheel encoders: rolled distance to ticks, floored, signed counters that wrap, seeded jitter."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from vinerow.config import RobotGeometry
from vinerow.sim.encoders import WheelEncoders, wrap_counter

G = RobotGeometry()
TICKS_PER_M = G.ticks_per_turn / (2 * math.pi * G.wheel_radius_m)


def encoders(start: tuple[int, int, int, int] = (0, 0, 0, 0), bits: int = 32, noise: float = 0.0,
             seed: int = 0) -> WheelEncoders:
    return WheelEncoders(G, start, bits, noise, np.random.default_rng(seed))


def test_counts_the_rolled_distance_floored_per_wheel() -> None:
    e = encoders(start=(10, 20, 30, 40))
    assert e.counts() == (10, 20, 30, 40)
    e.advance(np.array([0.5, -0.5, 1.0, 0.0]), 2.0)  # 1 m, -1 m, 2 m, still
    expect = [math.floor(d * TICKS_PER_M) for d in (1.0, -1.0, 2.0, 0.0)]
    assert e.counts() == (10 + expect[0], 20 + expect[1], 30 + expect[2], 40)
    assert expect[1] < 0  # rolling backwards counts down


def test_16_bit_counters_wrap() -> None:
    e = encoders(start=(32_000,) * 4, bits=16)
    e.advance(np.full(4, 1.0), 2000.0 / TICKS_PER_M)  # 2000 ticks
    assert e.counts() == (32_000 + 2000 - 65_536,) * 4


def test_jitter_is_seeded_and_not_accumulated() -> None:
    a, b, c = encoders(noise=2.0, seed=1), encoders(noise=2.0, seed=1), encoders(noise=2.0, seed=2)
    assert [a.counts() for _ in range(5)] == [b.counts() for _ in range(5)]
    assert a.counts() != c.counts()
    reads = np.array([a.counts() for _ in range(400)], dtype=np.float64)
    # floored reads of 0 + N(0, 2): centred half a tick below the true count, no random walk
    assert abs(float(reads.mean()) + 0.5) < 0.2


@given(value=st.integers(-(2**40), 2**40), bits=st.sampled_from([16, 24, 32]))
def test_wrap_counter_is_the_signed_residue(value: int, bits: int) -> None:
    out = wrap_counter(value, bits)
    assert -(2 ** (bits - 1)) <= out < 2 ** (bits - 1)
    assert (out - value) % (2**bits) == 0
