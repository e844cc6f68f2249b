"""The simulated wheel encoders: counters of the four wheels' rolled distance, as the thesis robot's.

Each counter counts ``ticks_per_turn`` per wheel revolution, up when the
wheel rolls forward, floored to whole ticks (quantisation), optionally with a
Gaussian read jitter of ``noise_ticks`` (not accumulated), and wraps around
as a signed ``counter_bits``-bit counter.
"""

from __future__ import annotations

import math

import numpy as np

from vinerow.config import RobotGeometry
from vinerow.records import FloatArray


def wrap_counter(value: int, bits: int) -> int:
    """``value`` as a signed ``bits``-bit counter reads it."""
    span = 1 << bits
    return ((value + span // 2) % span) - span // 2


class WheelEncoders:
    """Four counters RL, RR, FR, FL; :meth:`advance` rolls the wheels, :meth:`counts` reads them."""

    def __init__(self, geometry: RobotGeometry, start_ticks: tuple[int, int, int, int], counter_bits: int,
                 noise_ticks: float, rng: np.random.Generator) -> None:
        self._ticks_per_m = geometry.ticks_per_turn / (2.0 * math.pi * geometry.wheel_radius_m)
        self._start = start_ticks
        self._bits = counter_bits
        self._noise = noise_ticks
        self._rng = rng
        self._ticks = np.zeros(4)  # exact (fractional) ticks rolled since the start

    def advance(self, rim_mps: FloatArray, dt_s: float) -> None:
        """Each wheel rolled ``rim_mps * dt_s`` metres of its rim (negative backwards)."""
        self._ticks += rim_mps * dt_s * self._ticks_per_m

    def counts(self) -> tuple[int, int, int, int]:
        """The counters now (one draw of the read jitter when it is on)."""
        raw = self._ticks
        if self._noise > 0:
            raw = raw + self._rng.normal(0.0, self._noise, 4)
        out = [wrap_counter(math.floor(float(r)) + int(s), self._bits) for r, s in zip(raw, self._start, strict=True)]
        return (out[0], out[1], out[2], out[3])
