"""A straightforward Wong-Reece implementation: adaptive ``scipy.integrate.quad`` plus ``brentq``.

This is the independent reference for :mod:`vinerow.terramechanics.wheel`
(its tests compare against it) and the peer of ``bench/terra.py``.  It is
written directly from the thesis equations in the contact angle ``theta``,
with no substitution, no shared nodes and no warm start, so that it shares
nothing with the fast path but the physics.  It handles one wheel at a time
and is slow (milliseconds per wheel); do not use it in a loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scipy.integrate import quad
from scipy.optimize import brentq

from vinerow.errors import ConfigError, SoilError
from vinerow.terramechanics.soils import GRAVITY_M_S2, Soil
from vinerow.terramechanics.wheel import DEFAULT_MODEL, WheelModel


@dataclass(frozen=True)
class ReferenceForces:
    sinkage_m: float
    drawbar_pull_n: float
    torque_nm: float
    lateral_force_n: float
    entry_angle_rad: float
    normal_force_n: float
    steering_torque_nm: float


def _quad(f: object, a: float, b: float, epsrel: float) -> float:
    value, _err = quad(f, a, b, epsabs=0.0, epsrel=epsrel, limit=200)
    return float(value)


def reference_integrals(
    soil: Soil,
    radius_m: float,
    width_m: float,
    theta1: float,
    slip: float,
    *,
    model: WheelModel = DEFAULT_MODEL,
    slip_angle_rad: float = 0.0,
    epsrel: float = 1e-10,
) -> tuple[float, float, float, float, float]:
    """(F_N, F_DP, M_D, lateral force, steering torque) for a given entry angle theta_1, by adaptive quadrature."""
    r, b = radius_m, width_m
    n = soil.n
    c = soil.c_kPa * 1e3
    phi = math.radians(soil.phi_deg)
    k = soil.K_m
    csig = soil.kc_kN_per_m_n1 * 1e3 / b + soil.kphi_kN_per_m_n2 * 1e3  # (2.2)
    theta2 = model.rear_angle_rad
    theta_m = (model.c1 + model.c2 * slip) * theta1  # (2.4)
    v_over_romega = 1.0 - slip if slip >= 0 else 1.0 / max(1.0 + slip, 1e-12)
    tan_beta = math.tan(slip_angle_rad)

    def h(theta: float) -> float:  # (2.3)
        if theta >= theta_m:
            return r * (math.cos(theta) - math.cos(theta1))
        frac = (theta - theta2) / (theta_m - theta2)
        return r * (math.cos(theta1 - frac * (theta1 - theta_m)) - math.cos(theta1))

    def sigma(theta: float) -> float:  # (2.1)
        hv = h(theta)
        return csig * hv**n if hv > 0 else 0.0

    def tau_max(theta: float) -> float:  # (2.9)
        return c + sigma(theta) * math.tan(phi)

    def tau_x(theta: float) -> float:  # (2.8a), (2.10a)
        j = r * ((theta1 - theta) - v_over_romega * (math.sin(theta1) - math.sin(theta)))
        return tau_max(theta) * math.copysign(1.0 - math.exp(-abs(j) / k), j)

    def tau_y(theta: float) -> float:  # (2.8b), (2.10b)
        j = r * v_over_romega * (theta1 - theta) * tan_beta
        return tau_max(theta) * math.copysign(1.0 - math.exp(-abs(j) / k), j)

    psi_c = (math.pi - 2 * phi) / 4  # (2.15)
    d1 = 1 / math.tan(psi_c) + math.tan(phi + psi_c)  # (2.14a)
    d2 = 1 / math.tan(psi_c) + (1 / math.tan(psi_c)) ** 2 / (1 / math.tan(phi) if phi > 0 else math.inf)  # (2.14b)
    gamma = soil.density_kg_m3 * GRAVITY_M_S2

    def f_b(theta: float) -> float:  # (2.13), with unit weight rho g
        hv = h(theta)
        return d1 * hv * (c + 0.5 * d2 * gamma * hv) * (r - hv * math.cos(theta))

    def integrate(f: object) -> float:
        return _quad(f, theta_m, theta1, epsrel) + _quad(f, theta2, theta_m, epsrel)

    f_n = r * b * integrate(lambda t: sigma(t) * math.cos(t) + tau_x(t) * math.sin(t))  # (2.11a)
    f_dp = r * b * integrate(lambda t: tau_x(t) * math.cos(t) - sigma(t) * math.sin(t))  # (2.11b)
    m_d = r * r * b * integrate(tau_x)  # (2.17)
    lateral = 0.0
    m_s = 0.0
    if tan_beta != 0.0:
        lateral = r * b * integrate(tau_y)  # (2.11c)
        m_s = r * r * b * integrate(lambda t: math.sin(t) * tau_y(t))  # (2.19), shear part
        if model.bulldozing:
            lateral += math.copysign(integrate(f_b), tan_beta)  # (2.12) without the r b factor
            m_s += math.copysign(r * integrate(lambda t: math.sin(t) * f_b(t)), tan_beta)  # lever r sin(theta)
    return f_n, f_dp, m_d, -lateral, -m_s


def reference_wheel(
    soil: Soil,
    radius_m: float,
    width_m: float,
    load_n: float,
    slip: float,
    *,
    model: WheelModel = DEFAULT_MODEL,
    slip_angle_rad: float = 0.0,
    epsrel: float = 1e-10,
) -> ReferenceForces:
    """One wheel: brentq on theta_1 in (0, pi/2] so that F_N equals the load, then the forces there."""
    if not (radius_m > 0 and width_m > 0 and load_n > 0):
        raise ConfigError("radius, width and load must be positive")
    if not -1.0 <= slip <= 1.0:
        raise ConfigError(f"slip must be in [-1, 1], got {slip}")

    def residual(theta1: float) -> float:
        return (
            reference_integrals(
                soil, radius_m, width_m, theta1, slip, model=model, slip_angle_rad=0.0, epsrel=epsrel
            )[0]
            - load_n
        )

    hi = math.pi / 2
    if residual(hi) < 0:
        raise SoilError(f"soil {soil.name!r} cannot carry {load_n} N: sinkage would exceed the radius")
    theta1 = brentq(residual, 1e-9, hi, xtol=1e-15, rtol=1e-14, maxiter=200)
    f_n, f_dp, m_d, lat, m_s = reference_integrals(
        soil, radius_m, width_m, theta1, slip, model=model, slip_angle_rad=slip_angle_rad, epsrel=epsrel
    )
    return ReferenceForces(radius_m * (1 - math.cos(theta1)), f_dp, m_d, lat, theta1, f_n, m_s)
