"""Slip-aware torque distribution across the four driven wheels (thesis chapter 5's "future work").

Two pieces, both pure:

* :func:`distribute_torque` (feed-forward, model based).  Given each wheel's
  soil and load and the drawbar pull the robot needs (rolling resistance of
  the chassis, a slope, a towed implement), choose per-wheel torques.  All
  wheels move at one ground speed ``v``; wheel ``i`` at slip ``s_i`` delivers
  the drawbar pull ``DP_i(s_i)`` and draws the power ``T_i(s_i) v / (r (1 - s_i))``.
  Strategies:

  - ``"equal_torque"``: the thesis robot's behaviour (one command for all
    motors): the same torque on every wheel; a wheel on a soft patch slips
    more and may dig in (slip 1) while the others carry the robot.
  - ``"equal_slip"``: one common slip ``s`` with ``sum DP_i(s) = F``; the
    wheel on the soft patch gets the torque its soil can take at that slip.
  - ``"min_power"`` (default): minimise the input power per unit ground speed
    ``sum T_i / (r (1 - s_i))`` subject to ``sum DP_i(s_i) = F``.  By
    Lagrange the marginal costs ``P_i'(s_i) / DP_i'(s_i)`` are equal; each
    wheel's marginal cost curve is tabulated on a slip grid and the common
    multiplier found by bisection.  On identical wheels it gives equal slip
    and equal torques; with different soils or loads it shifts torque to the
    wheels with grip.

* :func:`slip_at_torque` (quasi-static wheel for a torque-driven simulator): the
  wheel spin settles much faster than the chassis moves, so under a motor
  torque ``T`` a wheel runs at the slip where the soil's resisting torque
  ``M_D(s)`` equals ``T``; its drawbar pull at that slip drives the robot.

* :func:`redistribute_by_slip` (feedback, model free): given a total torque
  and the measured per-wheel slips (``vinerow.estimation.slip``), take torque
  from wheels slipping above a target and give it to the others, keeping the
  total.  This is what a controller can do online without knowing the soil.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vinerow.errors import ConfigError
from vinerow.terramechanics._roots import IllinoisBracket, bisect_increasing
from vinerow.terramechanics.soils import Soil
from vinerow.terramechanics.wheel import DEFAULT_MODEL, WheelModel, wheel_forces

FloatArray = NDArray[np.float64]

STRATEGIES = ("equal_torque", "equal_slip", "min_power")


@dataclass(frozen=True)
class TorqueDistribution:
    """Per-wheel torques and the steady state they produce."""

    strategy: str
    torque_nm: FloatArray
    slip: FloatArray
    drawbar_pull_n: FloatArray
    sinkage_m: FloatArray
    required_pull_n: float
    power_per_speed_n: float  # sum T_i / (r (1 - s_i)): input power per m/s of ground speed (W s/m = N)
    feasible: bool  # the required pull is reached with every slip below max_slip

    @property
    def total_pull_n(self) -> float:
        return float(np.sum(self.drawbar_pull_n))

    @property
    def mean_slip(self) -> float:
        return float(np.mean(self.slip))

    @property
    def efficiency(self) -> float:
        """Tractive efficiency: drawbar power over input power (0 when no pull is delivered)."""
        if self.power_per_speed_n <= 0.0:
            return 0.0
        return max(0.0, self.total_pull_n) / self.power_per_speed_n


@dataclass(frozen=True)
class WheelCurves:
    """Drawbar pull, torque and sinkage of each wheel on a slip grid, shape (wheels, grid)."""

    slips: FloatArray
    drawbar_pull_n: FloatArray
    torque_nm: FloatArray
    sinkage_m: FloatArray


def _soils_for(soils: Soil | Sequence[Soil], count: int) -> list[Soil]:
    if isinstance(soils, Soil):
        return [soils] * count
    out = list(soils)
    if len(out) != count:
        raise ConfigError(f"need one soil per wheel: {count} loads but {len(out)} soils")
    for s in out:
        if not isinstance(s, Soil):
            raise ConfigError(f"soils must be Soil instances, got {type(s).__name__}")
    return out


def wheel_curves(
    soils: Soil | Sequence[Soil],
    radius_m: float,
    width_m: float,
    loads_n: ArrayLike,
    slips: ArrayLike,
    *,
    model: WheelModel = DEFAULT_MODEL,
) -> WheelCurves:
    """Each wheel's drawbar pull, torque and sinkage on the slip grid ``slips``."""
    loads = np.asarray(loads_n, dtype=np.float64).reshape(-1)
    grid = np.asarray(slips, dtype=np.float64).reshape(-1)
    if loads.size == 0 or grid.size == 0:
        raise ConfigError("wheel_curves needs at least one wheel and one slip")
    per_wheel = _soils_for(soils, loads.size)
    dp = np.empty((loads.size, grid.size))
    tq = np.empty_like(dp)
    zz = np.empty_like(dp)
    for i, (soil, load) in enumerate(zip(per_wheel, loads, strict=True)):
        f = wheel_forces(soil, radius_m, width_m, np.full(grid.size, load), grid, model=model)
        dp[i], tq[i], zz[i] = f.drawbar_pull_n, f.torque_nm, f.sinkage_m
    return WheelCurves(grid, dp, tq, zz)


def _interp_increasing(x_of: FloatArray, y: FloatArray, target: float) -> float:
    """x where the increasing tabulated y(x) reaches target (clamped to the grid)."""
    ym = np.maximum.accumulate(y)
    if target <= ym[0]:
        return float(x_of[0])
    if target >= ym[-1]:
        return float(x_of[-1])
    return float(np.interp(target, ym, x_of))


def distribute_torque(
    soils: Soil | Sequence[Soil],
    radius_m: float,
    width_m: float,
    loads_n: ArrayLike,
    required_pull_n: float,
    *,
    strategy: str = "min_power",
    model: WheelModel = DEFAULT_MODEL,
    max_slip: float = 0.9,
    grid_points: int = 91,
) -> TorqueDistribution:
    """Per-wheel torques that deliver ``required_pull_n`` in total (see the module doc for strategies).

    ``soils`` is one soil for all wheels or one per wheel (a wheel on a soft
    patch).  When the pull cannot be reached with slips below ``max_slip``
    the result has ``feasible = False`` and the wheels at ``max_slip``
    (equal_slip, min_power) or spinning (equal_torque, slip 1).
    """
    _check_distribution(strategy, required_pull_n, max_slip, grid_points)
    loads = np.asarray(loads_n, dtype=np.float64).reshape(-1)
    per_wheel = _soils_for(soils, loads.size)
    grid = np.linspace(0.0, 1.0, grid_points)
    curves = wheel_curves(per_wheel, radius_m, width_m, loads, grid, model=model)
    r = float(radius_m)
    if strategy == "equal_slip":
        slips, feasible = _equal_slip(curves, max_slip, required_pull_n)
    elif strategy == "equal_torque":
        slips, feasible = _equal_torque(curves, max_slip, required_pull_n)
    else:
        slips, feasible = _min_power(curves, r, max_slip, required_pull_n)

    # exact steady state at the chosen slips
    values = np.empty((3, loads.size))
    for i, soil in enumerate(per_wheel):
        f = wheel_forces(soil, radius_m, width_m, float(loads[i]), float(slips[i]), model=model)
        values[:, i] = (float(f.torque_nm), float(f.drawbar_pull_n), float(f.sinkage_m))
    torque, pull, sinkage = values
    denom = np.maximum(1.0 - slips, 1e-3)
    total_power = float(np.sum(torque / (r * denom)))
    return TorqueDistribution(strategy, torque, slips, pull, sinkage, float(required_pull_n), total_power, feasible)


def _check_distribution(strategy: str, required_pull_n: float, max_slip: float, grid_points: int) -> None:
    if strategy not in STRATEGIES:
        raise ConfigError(f"unknown torque strategy {strategy!r}; choose one of {', '.join(STRATEGIES)}")
    if not (math.isfinite(required_pull_n)):
        raise ConfigError(f"required_pull_n must be finite, got {required_pull_n!r}")
    if not 0.05 <= max_slip < 1.0:
        raise ConfigError(f"max_slip must be in [0.05, 1), got {max_slip!r}")
    if grid_points < 8:
        raise ConfigError(f"grid_points must be >= 8, got {grid_points}")


def _total_pull(curves: WheelCurves, slips: FloatArray) -> float:
    """The summed drawbar pull of the wheels at ``slips``, interpolated on the curves' grid."""
    grid, dp = curves.slips, curves.drawbar_pull_n
    return float(sum(np.interp(slips[i], grid, dp[i]) for i in range(dp.shape[0])))


def _equal_slip(curves: WheelCurves, max_slip: float, required_pull_n: float) -> tuple[FloatArray, bool]:
    """One common slip (at most ``max_slip``) where the summed pull reaches the required pull."""
    grid, dp = curves.slips, curves.drawbar_pull_n
    usable = grid <= max_slip + 1e-12
    total = dp[:, usable].sum(axis=0)
    feasible = not required_pull_n > total[-1]
    s_common = _interp_increasing(grid[usable], total, required_pull_n)
    return np.full(dp.shape[0], s_common), feasible


def _equal_torque(curves: WheelCurves, max_slip: float, required_pull_n: float) -> tuple[FloatArray, bool]:
    """One common torque: the total pull as a function of it, each wheel at the slip where its torque is that."""
    grid, tq = curves.slips, curves.torque_nm
    wheels = tq.shape[0]

    def slips_at(t: float) -> FloatArray:
        return np.array([_interp_increasing(grid, tq[i], t) if t <= tq[i, -1] else 1.0 for i in range(wheels)])

    t, feasible = bisect_increasing(
        lambda t: _total_pull(curves, slips_at(t)), float(np.max(tq[:, 0])), float(np.max(tq[:, -1])), required_pull_n
    )
    slips = slips_at(t)
    if np.any(slips[:] >= max_slip):
        feasible = feasible and bool(np.all(slips < max_slip))
    return slips, feasible


def _min_power(curves: WheelCurves, r: float, max_slip: float, required_pull_n: float) -> tuple[FloatArray, bool]:
    """Equal marginal costs ``P_i'(s_i) / DP_i'(s_i)``: the common multiplier by bisection (see the module doc)."""
    grid, dp, tq = curves.slips, curves.drawbar_pull_n, curves.torque_nm
    usable = grid <= max_slip + 1e-12
    g_use = grid[usable]
    power = tq[:, usable] / (r * (1.0 - g_use))
    d_power = np.gradient(power, g_use, axis=1)
    d_pull = np.maximum(np.gradient(dp[:, usable], g_use, axis=1), 1e-9)
    marginal = np.maximum.accumulate(d_power / d_pull, axis=1)

    def slips_for(lam: float) -> FloatArray:
        return np.array([_interp_increasing(g_use, marginal[i], lam) for i in range(dp.shape[0])])

    lam, feasible = bisect_increasing(
        lambda lam: _total_pull(curves, slips_for(lam)),
        float(marginal[:, 0].min()), float(marginal[:, -1].max()), required_pull_n,
    )
    return slips_for(lam), feasible


def slip_at_torque(
    soil: Soil,
    radius_m: float,
    width_m: float,
    load_n: float,
    torque_nm: float,
    *,
    model: WheelModel = DEFAULT_MODEL,
    tolerance: float = 1e-7,
) -> tuple[float, float, float]:
    """(slip, sinkage_m, drawbar_pull_n) of a wheel whose motor torque ``torque_nm`` balances the soil.

    Slip 1.0 when the torque exceeds what the soil resists even at full slip
    (the wheel spins up), -1.0 below the locked-wheel torque.  Illinois
    regula falsi on [0, 1] for driving torques, [-1, 0] for braking ones.
    """
    if not math.isfinite(torque_nm):
        raise ConfigError(f"torque_nm must be finite, got {torque_nm!r}")

    def at(slip: float, guess: float | None = None) -> tuple[float, float, float]:
        f = wheel_forces(soil, radius_m, width_m, load_n, slip, model=model, sinkage_guess_m=guess)
        return float(f.torque_nm) - torque_nm, float(f.sinkage_m), float(f.drawbar_pull_n)

    g0, z0, p0 = at(0.0)
    if g0 == 0.0:
        return 0.0, z0, p0
    end = 1.0 if g0 < 0.0 else -1.0
    g1, z1, p1 = at(end, z0)
    if (g1 < 0.0) == (g0 < 0.0):
        return end, z1, p1  # spins (or locks)
    b = IllinoisBracket(0.0, g0, end, g1) if end > 0 else IllinoisBracket(end, g1, 0.0, g0)
    z = z0
    for _ in range(200):
        mid = b.point()
        gm, z, pm = at(mid, z)
        if abs(gm) <= 1e-9 * max(abs(torque_nm), 1e-6) or b.hi - b.lo <= tolerance:
            return mid, z, pm
        b.update(mid, gm)
    return mid, z, pm


def redistribute_by_slip(
    total_torque_nm: float,
    measured_slip: ArrayLike,
    *,
    target_slip: float = 0.2,
    softness: float = 0.05,
) -> FloatArray:
    """Split ``total_torque_nm`` so that wheels slipping above ``target_slip`` get less.

    Weights ``w_i = 1 / (1 + exp((s_i - target) / softness))`` (a smooth
    step: about 1 below the target, about 0 well above it), normalised to
    keep the total.  Equal slips give equal torques; if every wheel slips
    far above the target the split is again equal (nothing better to do).
    """
    slips = np.asarray(measured_slip, dtype=np.float64).reshape(-1)
    if slips.size == 0 or not np.all(np.isfinite(slips)):
        raise ConfigError("measured_slip must be a non-empty array of finite numbers")
    if not math.isfinite(total_torque_nm):
        raise ConfigError(f"total_torque_nm must be finite, got {total_torque_nm!r}")
    if not (0.0 < target_slip < 1.0 and softness > 0.0):
        raise ConfigError("target_slip must be in (0, 1) and softness > 0")
    z = np.clip((slips - target_slip) / softness, -50.0, 50.0)
    w = 1.0 / (1.0 + np.exp(z))
    total_w = float(np.sum(w))
    if total_w < 1e-9:
        w = np.ones_like(slips)
        total_w = float(slips.size)
    result: FloatArray = total_torque_nm * w / total_w
    return result
