"""The thesis speed ramps (Appendix B.5 ``SecureVelShutdown`` and the accel branch) as pure functions.

Speeds here are the listing's normalised ``V`` in [-1, 1] (``V * Vmax`` is
the PWM sent to the motors, ``Vmax = 300``).  One call is one 10 Hz tick.

Thesis behaviour kept: a speed within ``secure_bound`` (0.07) of its target
snaps to it, otherwise it moves by ``AccelRate`` / ``DecelRate`` (0.05) per
tick.  So no tick ever changes the speed by more than
``max(secure_bound, accel, decel)`` = 0.07 (21 PWM).

Thesis bug fixed: the listing steps by ``sign(target) * AccelRate`` (B.5 lines
255, 334, 412, 420), i.e. *away from zero* whatever the current speed.  A
target smaller than the current speed of the same sign is never reached and
the speed grows without bound; vinerow steps towards the target,
``sign(target - V)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vinerow.checks import check_finite, check_positive
from vinerow.errors import VehicleError


@dataclass(frozen=True)
class RampConfig:
    accel_per_tick: float = 0.05  # B.5 line 26: AccelRate
    decel_per_tick: float = 0.05  # B.5 line 25: DecelRate
    secure_bound: float = 0.07  # B.5 line 27: secure_bound

    def __post_init__(self) -> None:
        for name in ("accel_per_tick", "decel_per_tick", "secure_bound"):
            check_positive(getattr(self, name), f"RampConfig.{name}")

    @property
    def max_step(self) -> float:
        """The largest change of ``V`` in one tick."""
        return max(self.secure_bound, self.accel_per_tick, self.decel_per_tick)

    def ticks_to_stop(self, speed: float) -> int:
        """At most this many ticks of ``shutdown_step`` bring ``speed`` to exactly zero."""
        excess = abs(speed) - self.secure_bound
        if excess <= 0:
            return 1 if speed != 0 else 0
        return math.ceil(excess / self.decel_per_tick) + 1


_EPS = 1e-12  # float slack so 0.12 - 0.05 counts as "within 0.07"


def ramp_toward(speed: float, target: float, config: RampConfig = RampConfig()) -> float:
    """One tick of the thesis ramp from ``speed`` towards ``target`` (direction bug fixed)."""
    check_finite(speed, "ramp speed", error=VehicleError)
    check_finite(target, "ramp target", error=VehicleError)
    gap = target - speed
    if abs(gap) <= config.secure_bound + _EPS:
        return target
    # speeding up (moving away from zero in the same direction) uses AccelRate, anything else DecelRate
    speeding_up = speed == 0.0 or (math.copysign(1.0, speed) == math.copysign(1.0, gap))
    step = config.accel_per_tick if speeding_up else config.decel_per_tick
    return speed + math.copysign(step, gap)


def shutdown_step(speed: float, config: RampConfig = RampConfig()) -> float:
    """One tick of ``SecureVelShutdown`` (B.5 lines 713-724): towards zero, snapping inside the bound."""
    check_finite(speed, "ramp speed", error=VehicleError)
    if abs(speed) > config.secure_bound + _EPS:
        return math.copysign(abs(speed) - config.decel_per_tick, speed)
    return 0.0


def secure_vel_shutdown(speed: float, config: RampConfig = RampConfig()) -> list[float]:
    """The whole profile the blocking thesis function publishes, one value per tick, ending at 0."""
    out: list[float] = []
    v = speed
    while v != 0.0:
        v = shutdown_step(v, config)
        out.append(v)
    return out
