"""Which periodic tasks run at a physics tick: one multi-rate schedule for the closed loop and the ROS simulator.

Time advances in physics ticks ``n`` (``t = n / physics_hz``).  A task at
``rate_hz`` is due at ``k / rate_hz`` for ``k = 0, 1, 2, ...`` and runs on the
first tick at or after each due time, at most once per tick: tick ``n``
runs it when ``floor(n * rate / physics)`` is larger than at ``n - 1`` (and
at ``n = 0``).  The ratio ``rate / physics`` is held as a fraction of
integers (each rate to the nearest fraction with a denominator up to 10^6),
so the count of runs over ``n`` ticks never drifts.  A task faster than the
physics runs on every tick.  The schedule is pure: it holds no count of
what ran, only the rates.
"""

from __future__ import annotations

from collections.abc import Mapping
from fractions import Fraction

from vinerow.checks import check_positive
from vinerow.errors import SimulationError

_MAX_DENOMINATOR = 1_000_000


def _rational(value: float, name: str) -> Fraction:
    return Fraction(check_positive(value, name, error=SimulationError)).limit_denominator(_MAX_DENOMINATOR)


class MultiRateSchedule:
    """Tasks named by ``rates_hz`` on a ``physics_hz`` tick; :meth:`due` says which run at a tick."""

    def __init__(self, physics_hz: float, rates_hz: Mapping[str, float]) -> None:
        physics = _rational(physics_hz, "physics_hz")
        self.physics_hz = float(physics_hz)
        self.rates_hz = dict(rates_hz)
        # per task (p, q) with rate / physics = p / q
        self._ratios: dict[str, tuple[int, int]] = {}
        for name, rate in self.rates_hz.items():
            ratio = _rational(rate, f"rate of {name!r}") / physics
            self._ratios[name] = (ratio.numerator, ratio.denominator)

    def runs(self, name: str, tick: int) -> bool:
        """Whether task ``name`` runs at physics tick ``tick`` (``>= 0``)."""
        p, q = self._ratios[name]
        return tick == 0 or (tick * p) // q > ((tick - 1) * p) // q

    def due(self, tick: int) -> tuple[str, ...]:
        """The tasks that run at ``tick``, in the order of ``rates_hz``."""
        return tuple(name for name in self._ratios if self.runs(name, tick))

    def count(self, name: str, ticks: int) -> int:
        """How many times task ``name`` runs in the ticks ``0 .. ticks - 1``."""
        if ticks <= 0:
            return 0
        p, q = self._ratios[name]
        return ticks if p >= q else ((ticks - 1) * p) // q + 1
