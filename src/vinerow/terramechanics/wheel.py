"""Rigid wheel on deformable soil: the Wong-Reece model of thesis chapter 2.2.2.

Equations (thesis numbering):

* normal stress ``sigma = (k_c/b + k_phi) h(theta)^n`` (2.1, 2.2) with the
  front/rear sinkage ``h(theta)`` of (2.3) and the maximum-stress angle
  ``theta_m = (c1 + c2 s) theta_1`` (2.4);
* Janosi-Hanamoto shear ``tau = (c + sigma tan phi)(1 - exp(-j/K))`` (2.8, 2.9)
  with the shear displacements ``j_x``, ``j_y`` of (2.10);
* vertical force, drawbar pull, lateral force (2.11), the bulldozing
  resistance (2.12-2.15), the driving torque (2.17) and the steering
  resistance torque (2.19) by integration over the contact angle
  ``theta in [theta_2, theta_1]``;
* the entry angle ``theta_1`` (hence the sinkage ``z = r (1 - cos theta_1)``)
  found so that the vertical force equals the wheel load.

Slip: ``s = 1 - v/(r omega)`` for driving (0 <= s <= 1) and the skid form
``s = r omega / v - 1`` for braking (-1 <= s < 0).  Inside, both become the
velocity ratio ``q = v / (r omega)`` (``1 - s`` driving, ``1/(1 + s)``
braking) which enters ``j_x`` and ``j_y``; the thesis writes ``(1 - s)``,
which is only the driving form.

Thesis fixes (see docs/terramechanics.md): the bulldozing force (2.12) has no
``r b`` factor (it would not be a force), the soil weight in (2.13) is
``rho g`` not ``rho``, ``D_2`` in (2.14b) divides by ``cot phi`` (the
thesis prints ``cot psi``), and in (2.19) the bulldozing part has the lever
``r`` only (``r^2 b f_B`` would not be a torque).

Numerics: each region is integrated with fixed-order Gauss-Legendre after the
substitution ``theta = theta_end -/+ Delta u^3`` that removes most of the
``h^n`` endpoint singularity; the front and rear nodes are mirrored so both
regions share one ``h^n`` evaluation; braking uses composite panels (the
shear displacement changes sign inside the contact).  The sinkage solve is a
bracketed Newton step in log-log coordinates on ``theta_1`` (the vertical
force is close to a power law of ``theta_1``; its derivative comes from the
same quadrature loop) with a bisection fallback, all wheels in one numba call.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from vinerow.checks import check_finite, check_positive
from vinerow.errors import ConfigError, SoilError
from vinerow.terramechanics._roots import IllinoisBracket
from vinerow.terramechanics.soils import GRAVITY_M_S2, Soil

FloatArray = NDArray[np.float64]

GAUSS_ORDER = 6  # nodes per contact region; see docs/terramechanics.md for the accuracy study
_SUBST_POWER = 3.0
_HALF_PI = 0.5 * math.pi
_MAX_ENTRY_RAD = _HALF_PI  # sinkage equal to the radius: the soil cannot carry the load
_LOAD_RTOL = 1e-7  # sinkage solve stops when |F_N - W| <= _LOAD_RTOL W


def gauss_nodes(order: int, power: float = _SUBST_POWER, panels: int = 1) -> tuple[FloatArray, FloatArray]:
    """Nodes ``g(u) = u^power`` and weights ``w g'(u)`` of (composite) Gauss-Legendre on u in [0, 1]."""
    if order < 1 or panels < 1:
        raise ConfigError(f"Gauss-Legendre order and panels must be >= 1, got {order}, {panels}")
    x, w = np.polynomial.legendre.leggauss(order)
    edges = np.linspace(0.0, 1.0, panels + 1)
    u = np.concatenate([a + 0.5 * (x + 1.0) * (b - a) for a, b in itertools.pairwise(edges)])
    wu = np.concatenate([0.5 * w * (b - a) for a, b in itertools.pairwise(edges)])
    g = u**power
    gw = wu * power * u ** (power - 1.0)
    return np.ascontiguousarray(g), np.ascontiguousarray(gw)


_NODES, _WEIGHTS = gauss_nodes(GAUSS_ORDER)
# Braking (s < 0): the shear displacement j changes sign inside the contact, and the shear factor
# sign(j)(1 - exp(-|j|/K)) has a jump in its second derivative there; panels keep the error small.
BRAKING_PANELS = 4
_NODES_BRAKING, _WEIGHTS_BRAKING = gauss_nodes(GAUSS_ORDER, panels=BRAKING_PANELS)


@dataclass(frozen=True)
class WheelModel:
    """Wong-Reece model constants (thesis eq. 2.4 and its reference [22])."""

    c1: float = 0.4  # theta_m coefficient, "typical c1 = 0.4" (ch. 2.2.2)
    c2: float = 0.15  # theta_m slip coefficient, "c2 in [0, 0.3]" (ch. 2.2.2): middle value
    rear_angle_rad: float = 0.0  # theta_2 <= 0; 0 = driven rigid wheel with no rear contact (issue 6)
    bulldozing: bool = True  # add the side bulldozing force F_B (2.12) to the lateral force

    def __post_init__(self) -> None:
        if not (math.isfinite(self.c1) and math.isfinite(self.c2)):
            raise ConfigError("WheelModel.c1 and c2 must be finite")
        if not (self.c1 - abs(self.c2) > 0.0 and self.c1 + abs(self.c2) < 1.0):
            raise ConfigError(
                f"WheelModel needs 0 < c1 - |c2| and c1 + |c2| < 1 so that theta_2 < theta_m < theta_1 "
                f"for every slip in [-1, 1]; got c1={self.c1}, c2={self.c2}"
            )
        if not (math.isfinite(self.rear_angle_rad) and -_HALF_PI < self.rear_angle_rad <= 0.0):
            raise ConfigError(f"WheelModel.rear_angle_rad must be in (-pi/2, 0], got {self.rear_angle_rad!r}")


DEFAULT_MODEL = WheelModel()


class _Row:
    """A read-only attribute that is row ``index`` of the owner's ``values`` (a view, no copy)."""

    def __init__(self, index: int) -> None:
        self.index = index

    def __get__(self, owner: WheelForces, owner_type: type | None = None) -> FloatArray:
        row: FloatArray = owner.values[self.index]
        return row


@dataclass(frozen=True)
class WheelForces:
    """Steady-state wheel-soil forces, one entry per wheel (arrays of the broadcast input shape).

    ``values`` holds the six rows in one ``(6, *shape)`` array (one allocation per
    call); the named row attributes are views into it.
    ``drawbar_pull_n`` is along the wheel's heading (positive pushes the wheel
    forward), ``torque_nm`` is the driving torque the soil resists (positive
    when driving), ``lateral_force_n`` is the soil's lateral reaction
    including bulldozing, opposing the side slip (negative for a positive
    ``slip_angle_rad``), ``entry_angle_rad`` is theta_1, ``steering_torque_nm``
    the soil's moment about the wheel's vertical axis from the lateral stresses
    and bulldozing (2.19; the lateral force elements times their lever
    ``r sin theta`` ahead of the axle), with the sign of ``lateral_force_n``.
    """

    values: FloatArray

    sinkage_m = _Row(0)
    drawbar_pull_n = _Row(1)
    torque_nm = _Row(2)
    lateral_force_n = _Row(3)
    entry_angle_rad = _Row(4)
    steering_torque_nm = _Row(5)


# --- compiled kernel ----------------------------------------------------------


@njit(cache=True, fastmath=False, nogil=True)  # type: ignore[misc]
def _shear(j: float, inv_k: float) -> float:
    return math.copysign(1.0 - math.exp(-abs(j) * inv_k), j)


@njit(cache=True, fastmath={"contract", "arcp", "reassoc", "nsz"}, nogil=True)  # type: ignore[misc]
def _integrals(
    th1: float,
    r: float,
    n: float,
    csig: float,
    c: float,
    tanphi: float,
    inv_k: float,
    q: float,
    s: float,
    c1: float,
    c2: float,
    th2: float,
    tanb: float,
    gamma: float,
    d1: float,
    d2: float,
    nodes: Any,
    weights: Any,
) -> tuple[float, float, float, float, float, float, float, float]:
    """Unscaled integrals over the contact: (Fz/(rb), Fx/(rb), T/(r^2 b), Fy_shear/(rb), F_bulldozing,
    dFz/dtheta_1 /(rb), M_S,shear/(r^2 b), M_S,bulldozing/r)."""
    kappa = c1 + c2 * s
    thm = kappa * th1
    df = th1 - thm
    dr = thm - th2
    cos1 = math.cos(th1)
    sin1 = math.sin(th1)
    fz = 0.0
    dfz = 0.0  # d fz / d theta_1, for the Newton step of the sinkage solve
    fx = 0.0
    tq = 0.0
    fy = 0.0
    fb = 0.0
    my = 0.0  # int sin(theta) tau_y: steering torque of the shear (2.19)
    mb = 0.0  # int sin(theta) f_B: steering torque of the bulldozing force
    lateral = tanb != 0.0
    for k in range(nodes.shape[0]):
        g = nodes[k]
        w = weights[k]
        tf = th1 - df * g
        tr = th2 + dr * g
        dtf = 1.0 - (1.0 - kappa) * g  # d tf / d theta_1
        dtr = kappa * g
        cf = math.cos(tf)
        sf = math.sin(tf)
        cr = math.cos(tr)
        sr = math.sin(tr)
        h = r * (cf - cos1)
        if h > 0.0:
            sig = csig * math.exp(n * math.log(h))
            dsig = n * sig * r * (sin1 - sf * dtf) / h
        else:
            sig = 0.0
            dsig = 0.0
        tmax = c + sig * tanphi
        dtmax = dsig * tanphi
        jf = r * ((th1 - tf) - q * (sin1 - sf))
        jr = r * ((th1 - tr) - q * (sin1 - sr))
        ef = math.exp(-abs(jf) * inv_k)
        er = math.exp(-abs(jr) * inv_k)
        shf = math.copysign(1.0 - ef, jf)
        shr = math.copysign(1.0 - er, jr)
        djf = r * ((1.0 - dtf) - q * (cos1 - cf * dtf))
        djr = r * ((1.0 - dtr) - q * (cos1 - cr * dtr))
        tauf = tmax * shf
        taur = tmax * shr
        dtauf = dtmax * shf + tmax * ef * inv_k * djf
        dtaur = dtmax * shr + tmax * er * inv_k * djr
        wf = w * df
        wr = w * dr
        intf = sig * cf + tauf * sf
        intr = sig * cr + taur * sr
        fz += wf * intf + wr * intr
        dfz += w * (
            (1.0 - kappa) * intf
            + df * (dsig * cf - sig * sf * dtf + dtauf * sf + tauf * cf * dtf)
            + kappa * intr
            + dr * (dsig * cr - sig * sr * dtr + dtaur * sr + taur * cr * dtr)
        )
        fx += wf * (tauf * cf - sig * sf) + wr * (taur * cr - sig * sr)
        tq += wf * tauf + wr * taur
        if lateral:
            jyf = r * q * (th1 - tf) * tanb
            jyr = r * q * (th1 - tr) * tanb
            tyf = tmax * _shear(jyf, inv_k)
            tyr = tmax * _shear(jyr, inv_k)
            fy += wf * tyf + wr * tyr
            my += wf * tyf * sf + wr * tyr * sr
            if h > 0.0:
                pb = d1 * h * (c + 0.5 * d2 * gamma * h)
                fbf = pb * (r - h * cf)
                fbr = pb * (r - h * cr)
                fb += wf * fbf + wr * fbr
                mb += wf * fbf * sf + wr * fbr * sr
    return fz, fx, tq, fy, fb, dfz, my, mb


@njit(cache=True, fastmath=False, nogil=True)  # type: ignore[misc]
def _solve_wheels(p: Any, loads: Any, slips: Any, tanbs: Any, guesses: Any, out: Any) -> tuple[int, int]:
    """Solve every wheel; returns (status, index). Status 0 ok, 1 bad load, 2 bad slip, 3 cannot carry,
    4 bad slip angle, 5 bad sinkage guess, 6 no convergence.  ``p`` is the parameter vector of :func:`_param_vector`."""
    r, b, n, kc, kphi, c, tanphi, inv_k = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]
    gamma, d1, d2, c1, c2, th2 = p[8], p[9], p[10], p[11], p[12], p[13]
    m = out.shape[1]
    nl = loads.shape[0]
    ns = slips.shape[0]
    nb = tanbs.shape[0]
    ng = guesses.shape[0]
    csig = kc / b + kphi
    rb = r * b
    bekker = 1.0 / ((3.0 - n) * (kc + b * kphi) * math.sqrt(2.0 * r) / 3.0) if n < 3.0 else 0.0
    for i in range(m):
        w = loads[i if nl > 1 else 0]
        s = slips[i if ns > 1 else 0]
        tanb = tanbs[i if nb > 1 else 0]
        if not (w > 0.0 and w < math.inf):
            return 1, i
        if not (s >= -1.0 and s <= 1.0):
            return 2, i
        if not (abs(tanb) < math.inf):
            return 4, i
        q = 1.0 - s if s >= 0.0 else 1.0 / max(1.0 + s, 1e-12)
        nodes = _NODES if s >= 0.0 else _NODES_BRAKING
        weights = _WEIGHTS if s >= 0.0 else _WEIGHTS_BRAKING
        # initial entry angle: the previous step's sinkage, else Bekker's closed form for a rigid wheel
        if ng > 0:
            zg = guesses[i if ng > 1 else 0]
            if not (zg >= 0.0 and zg < math.inf):
                return 5, i
            x = math.acos(max(-1.0, 1.0 - zg / r)) if zg > 0.0 else 0.0
        else:
            z0 = (w * bekker) ** (2.0 / (2.0 * n + 1.0)) if bekker > 0.0 else 0.1 * r
            x = math.acos(max(-1.0, 1.0 - z0 / r)) if z0 < r else 1.3
        x = min(max(x, 1e-4), _MAX_ENTRY_RAD)
        lo = 0.0
        hi = _MAX_ENTRY_RAD
        hi_checked = False
        fx, tq, fy, fb, my, mb = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        ok = False
        for _it in range(80):
            fz, fx, tq, fy, fb, dfz, my, mb = _integrals(
                x, r, n, csig, c, tanphi, inv_k, q, s, c1, c2, th2, tanb, gamma, d1, d2, nodes, weights
            )
            f = fz * rb
            res = f - w
            if abs(res) <= _LOAD_RTOL * w:
                ok = True
                break
            if res < 0.0:
                lo = max(lo, x)
                if x >= _MAX_ENTRY_RAD:
                    return 3, i
            else:
                hi = min(hi, x)
                hi_checked = True
            # Newton in log-log coordinates: F ~ A x^a with the local exponent a = x F'/F
            a = x * dfz / fz if fz > 0.0 else 0.0
            if not (a > 0.05 and a < 100.0):
                a = 2.0 * n + 1.0
            nx = x * (w / f) ** (1.0 / a) if f > 0.0 else 2.0 * x
            if nx >= hi or nx <= lo:
                nx = 0.5 * (lo + hi) if (hi_checked or nx <= lo) else hi
            if abs(nx - x) <= 1e-14:
                ok = True
                break
            x = nx
        if not ok:
            return 6, i
        out[0, i] = r * (1.0 - math.cos(x))
        out[1, i] = fx * rb
        out[2, i] = tq * r * rb
        lat = fy * rb
        mst = my * r * rb
        if tanb != 0.0:
            lat += math.copysign(fb, tanb)
            mst += math.copysign(mb * r, tanb)
        out[3, i] = -lat if lat != 0.0 else 0.0
        out[4, i] = x
        out[5, i] = -mst if mst != 0.0 else 0.0
    return 0, 0


# --- public API ---------------------------------------------------------------


def _soil_constants(soil: Soil) -> tuple[float, ...]:
    """SI constants of a soil, memoised in ``soil.derived``."""
    cached: tuple[float, ...] | None = soil.derived.get("wheel_constants")
    if cached is not None:
        return cached
    phi = soil.phi_rad
    psi_c = 0.25 * (math.pi - 2.0 * phi)  # (2.15)
    cot_psi = 1.0 / math.tan(psi_c)
    d1 = cot_psi + math.tan(phi + psi_c)  # (2.14a)
    d2 = cot_psi + cot_psi**2 * math.tan(phi)  # (2.14b), cot^2 psi_c / cot phi (thesis prints cot psi)
    constants = (
        float(soil.n),
        soil.kc_si,
        soil.kphi_si,
        soil.c_pa,
        math.tan(phi),
        1.0 / soil.K_m,
        soil.density_kg_m3 * GRAVITY_M_S2,
        d1,
        d2,
    )
    soil.derived["wheel_constants"] = constants
    return constants


def _param_vector(soil: Soil, r: float, b: float, model: WheelModel) -> FloatArray:
    """The kernel's parameter vector, memoised per (radius, width, model) in ``soil.derived``."""
    cache: dict[tuple[float, float, int], tuple[WheelModel, FloatArray]] | None = soil.derived.get("wheel_params")
    if cache is None:
        cache = {}
        soil.derived["wheel_params"] = cache
    key = (r, b, id(model))
    hit = cache.get(key)
    if hit is not None and hit[0] is model:
        return hit[1]
    n, kc, kphi, c, tanphi, inv_k, gamma, d1, d2 = _soil_constants(soil)
    vec = np.array(
        (r, b, n, kc, kphi, c, tanphi, inv_k, gamma, d1 if model.bulldozing else 0.0, d2,
         model.c1, model.c2, model.rear_angle_rad),
        dtype=np.float64,
    )
    if len(cache) > 256:
        cache.clear()
    cache[key] = (model, vec)
    return vec


_EMPTY = np.empty(0, dtype=np.float64)
_ZERO = np.zeros(1, dtype=np.float64)


def _as_float_array(name: str, value: ArrayLike) -> FloatArray:
    if type(value) is np.ndarray and value.dtype == np.float64:
        return value
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be numbers, got {value!r}") from None


def wheel_forces(
    soil: Soil,
    radius_m: float,
    width_m: float,
    load_n: ArrayLike,
    slip: ArrayLike,
    *,
    model: WheelModel = DEFAULT_MODEL,
    slip_angle_rad: ArrayLike = 0.0,
    sinkage_guess_m: ArrayLike | None = None,
) -> WheelForces:
    """Wong-Reece forces of driven rigid wheels in steady state, sinkage solved from the load.

    ``load_n``, ``slip``, ``slip_angle_rad`` and ``sinkage_guess_m`` may be
    scalars or arrays of one common shape (scalars broadcast).  Pass the
    previous step's ``sinkage_m`` as ``sinkage_guess_m`` to warm-start the
    sinkage solve.  Raises ConfigError for a non-positive radius, width or
    load, a slip outside [-1, 1] or a bad slip angle; SoilError when the soil
    cannot carry the load (sinkage would exceed the wheel radius).  The
    checks of the per-wheel values run inside the compiled kernel, so a call
    costs a few microseconds (bench/terra.py).
    """
    if not (type(radius_m) is float and 0.0 < radius_m < math.inf):
        radius_m = check_positive(radius_m, "wheel radius_m")
    if not (type(width_m) is float and 0.0 < width_m < math.inf):
        width_m = check_positive(width_m, "wheel width_m")
    loads = _as_float_array("load_n", load_n)
    slips = _as_float_array("slip", slip)
    shape = loads.shape
    if slips.shape != shape:
        if not shape:
            shape = slips.shape
        elif slips.shape:
            raise ConfigError(f"load_n shape {loads.shape} and slip shape {slips.shape} differ")
    if type(slip_angle_rad) is float or type(slip_angle_rad) is int:
        if slip_angle_rad == 0:
            tanbs = _ZERO
        elif abs(slip_angle_rad) < _HALF_PI:
            tanbs = np.array([math.tan(slip_angle_rad)])
        else:
            raise ConfigError(f"slip_angle_rad must be in (-pi/2, pi/2), got {slip_angle_rad!r}")
    else:
        betas = _as_float_array("slip_angle_rad", slip_angle_rad)
        if betas.shape and betas.shape != shape:
            if shape:
                raise ConfigError(f"slip_angle_rad shape {betas.shape} does not match {shape}")
            shape = betas.shape
        if not np.all(np.abs(betas) < _HALF_PI):
            raise ConfigError("slip_angle_rad must be finite and in (-pi/2, pi/2)")
        tanbs = np.tan(betas).reshape(-1)
    if sinkage_guess_m is None:
        guesses = _EMPTY
    else:
        guesses = _as_float_array("sinkage_guess_m", sinkage_guess_m)
        if guesses.shape and guesses.shape != shape:
            raise ConfigError(f"sinkage_guess_m shape {guesses.shape} does not match {shape}")
        if guesses.ndim != 1:
            guesses = guesses.reshape(-1)
    size = math.prod(shape)
    if size == 0:
        raise ConfigError("wheel_forces needs at least one wheel (empty load_n or slip)")
    out = np.empty((6, size))
    status, index = _solve_wheels(
        _param_vector(soil, radius_m, width_m, model),
        loads if loads.ndim == 1 else loads.reshape(-1),
        slips if slips.ndim == 1 else slips.reshape(-1),
        tanbs,
        guesses,
        out,
    )
    if status:
        _raise(status, index, soil, radius_m, width_m, loads, slips, guesses)
    if len(shape) != 1:
        out = out.reshape((6, *shape))
    return WheelForces(out)


def _raise(
    status: int, index: int, soil: Soil, r: float, b: float, loads: FloatArray, slips: FloatArray, guesses: FloatArray
) -> None:
    def pick(arr: FloatArray) -> float:
        flat = arr.reshape(-1)
        return float(flat[index if flat.size > 1 else 0])

    if status == 1:
        raise ConfigError(f"wheel load_n must be a positive finite number of newtons, got {pick(loads)!r}")
    if status == 2:
        raise ConfigError(f"slip must be in [-1, 1], got {pick(slips)!r}")
    if status == 4:
        raise ConfigError("slip_angle_rad must be finite")
    if status == 5:
        raise ConfigError(f"sinkage_guess_m must be >= 0 and finite, got {pick(guesses)!r}")
    if status == 6:  # not seen in tests; kept so that a failure is an error, never a wrong number
        raise SoilError(
            f"soil {soil.name!r}: the sinkage solve did not converge for {pick(loads):.1f} N at slip {pick(slips):.3f}"
        )
    raise SoilError(
        f"soil {soil.name!r} cannot carry {pick(loads):.1f} N on a wheel of radius {r} m and width {b} m "
        f"at slip {pick(slips):.3f}: the sinkage would exceed the wheel radius"
    )


def equilibrium_slip(
    soil: Soil,
    radius_m: float,
    width_m: float,
    load_n: float,
    *,
    resistance_n: float = 0.0,
    model: WheelModel = DEFAULT_MODEL,
    tolerance: float = 1e-6,
) -> tuple[float, float]:
    """(slip, sinkage_m) at which a driven wheel's drawbar pull equals ``resistance_n``.

    Steady driving on flat ground: with ``resistance_n = 0`` the wheel only
    overcomes its own compaction resistance.  Returns slip 1.0 (and the
    sinkage there) when the drawbar pull never reaches the resistance in
    [0, 1]: the wheel digs in and the robot is stuck.  The drawbar pull is
    increasing in slip for the Wong-Reece model on a fixed soil, so a
    bisection on [0, 1] finds the root.
    """
    load = check_positive(load_n, "wheel load_n")
    res = check_finite(resistance_n, "resistance_n")
    if not 0.0 < tolerance < 0.1:
        raise ConfigError(f"tolerance must be in (0, 0.1), got {tolerance!r}")

    def pull(s: float, guess: float | None) -> tuple[float, float]:
        f = wheel_forces(soil, radius_m, width_m, load, s, model=model, sinkage_guess_m=guess)
        return float(f.drawbar_pull_n) - res, float(f.sinkage_m)

    f0, z0 = pull(0.0, None)
    if f0 >= 0.0:
        return 0.0, z0
    f1, z1 = pull(1.0, z0)
    if f1 < 0.0:
        return 1.0, z1
    b = IllinoisBracket(0.0, f0, 1.0, f1)
    z = z0
    for _ in range(200):
        if b.hi - b.lo <= tolerance:
            break
        mid = b.point()
        fm, z = pull(mid, z)
        if abs(fm) <= 1e-9 * load:
            return mid, z
        b.update(mid, fm)
    s_eq = b.hi if abs(b.f_hi) < abs(b.f_lo) else b.lo
    return s_eq, pull(s_eq, z)[1]
