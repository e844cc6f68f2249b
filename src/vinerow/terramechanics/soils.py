"""Soil table for the Bekker / Wong-Reece wheel model, with sources and units.

The Bekker and Mohr-Coulomb parameters (n, k_c, k_phi, c, phi) are the ones
tabulated by J. Y. Wong, *Theory of Ground Vehicles* (4th ed., Wiley 2008),
chapter 2 (the table of terrain values collecting Bekker's Land Locomotion
Laboratory (LLL) data and Wong's own measurements).  That table has no shear
deformation modulus K and no density; the values of ``K_m`` and
``density_kg_m3`` below are typical values for the soil type (about 1-2.5 cm
for sands and loams, 0.6 cm for the firm clays, 3 cm for snow) chosen by
vinerow, and are marked as assumed in each ``source``.

Units are the conventional ones named in the field names; :meth:`Soil.kc_si`
and friends convert to SI (N, m, Pa), which is what the model uses inside.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from vinerow.errors import SoilError

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class Soil:
    """Bekker pressure-sinkage and Mohr-Coulomb / Janosi-Hanamoto shear parameters of one soil."""

    name: str
    n: float  # sinkage exponent, dimensionless
    kc_kN_per_m_n1: float  # cohesive modulus of deformation k_c, kN/m^(n+1)
    kphi_kN_per_m_n2: float  # frictional modulus of deformation k_phi, kN/m^(n+2)
    c_kPa: float  # cohesion, kPa
    phi_deg: float  # internal friction angle, degrees
    K_m: float  # Janosi-Hanamoto shear deformation modulus K (K_x = K_y), metres
    density_kg_m3: float = 1600.0  # bulk density, for the bulldozing term
    source: str = "custom"
    # what models derive from the parameters, memoised per instance (terramechanics.wheel: the SI constants and
    # the kernel's parameter vectors); not part of the soil's value: outside __init__, ==, hash and repr, and
    # fresh in a dataclasses.replace copy
    derived: dict[str, Any] = dataclasses.field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for field in ("n", "kc_kN_per_m_n1", "kphi_kN_per_m_n2", "c_kPa", "phi_deg", "K_m", "density_kg_m3"):
            value = getattr(self, field)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise SoilError(f"soil {self.name!r}: {field} must be a finite number, got {value!r}")
        if not 0.0 < self.n <= 3.0:
            raise SoilError(f"soil {self.name!r}: sinkage exponent n must be in (0, 3], got {self.n!r}")
        if self.kc_kN_per_m_n1 < 0 or self.kphi_kN_per_m_n2 < 0:
            raise SoilError(f"soil {self.name!r}: k_c and k_phi must be >= 0")
        if self.kc_kN_per_m_n1 == 0 and self.kphi_kN_per_m_n2 == 0:
            raise SoilError(f"soil {self.name!r}: k_c and k_phi cannot both be zero (no bearing capacity)")
        if self.c_kPa < 0:
            raise SoilError(f"soil {self.name!r}: cohesion c must be >= 0 kPa, got {self.c_kPa!r}")
        if not 0.0 <= self.phi_deg < 60.0:
            raise SoilError(f"soil {self.name!r}: friction angle phi must be in [0, 60) degrees, got {self.phi_deg!r}")
        if self.c_kPa == 0 and self.phi_deg == 0:
            raise SoilError(f"soil {self.name!r}: c and phi cannot both be zero (no shear strength)")
        if self.K_m <= 0:
            raise SoilError(f"soil {self.name!r}: shear deformation modulus K must be > 0 m, got {self.K_m!r}")
        if self.density_kg_m3 <= 0:
            raise SoilError(f"soil {self.name!r}: density must be > 0 kg/m^3, got {self.density_kg_m3!r}")

    # --- SI conversions -----------------------------------------------------
    @property
    def kc_si(self) -> float:
        """k_c in N/m^(n+1)."""
        return self.kc_kN_per_m_n1 * 1e3

    @property
    def kphi_si(self) -> float:
        """k_phi in N/m^(n+2)."""
        return self.kphi_kN_per_m_n2 * 1e3

    @property
    def c_pa(self) -> float:
        return self.c_kPa * 1e3

    @property
    def phi_rad(self) -> float:
        return math.radians(self.phi_deg)

    def pressure_modulus(self, width_m: float) -> float:
        """Bekker's C_sigma = k_c / b + k_phi (thesis eq. 2.2), in N/m^(n+2)."""
        return self.kc_si / width_m + self.kphi_si

    @classmethod
    def from_params(
        cls,
        n: float,
        kc_kN_per_m_n1: float,
        kphi_kN_per_m_n2: float,
        c_kPa: float,
        phi_deg: float,
        K_m: float,
        *,
        density_kg_m3: float = 1600.0,
        name: str = "custom",
    ) -> Soil:
        """A custom soil from its parameters in the table's units."""
        return cls(name, n, kc_kN_per_m_n1, kphi_kN_per_m_n2, c_kPa, phi_deg, K_m, density_kg_m3, "custom parameters")


_WONG = "Wong, Theory of Ground Vehicles, 4th ed. (2008), ch. 2 table of terrain values"
_K_ASSUMED = "K and density assumed by vinerow (typical for the soil type)"

_TABLE = (
    # name, n, kc kN/m^(n+1), kphi kN/m^(n+2), c kPa, phi deg, K m, density kg/m^3, origin of the data
    ("dry sand", 1.1, 0.99, 1528.43, 1.04, 28.0, 0.025, 1600.0, "LLL dry sand, 0% moisture"),
    ("sandy loam", 0.7, 5.27, 1515.04, 1.72, 29.0, 0.025, 1500.0, "LLL sandy loam, 15% moisture"),
    ("wet sandy loam", 0.2, 2.56, 43.12, 1.38, 38.0, 0.025, 1700.0, "LLL sandy loam, 22% moisture"),
    ("clayey soil", 0.5, 13.19, 692.15, 4.14, 13.0, 0.02, 1600.0, "Thailand clayey soil, 38% moisture"),
    ("wet clayey soil", 0.7, 16.03, 1262.53, 2.07, 10.0, 0.02, 1700.0, "Thailand clayey soil, 55% moisture"),
    ("heavy clay", 0.13, 12.70, 1555.95, 68.95, 34.0, 0.006, 1800.0, "WES heavy clay, 25% moisture"),
    ("lean clay", 0.2, 16.43, 1724.69, 68.95, 20.0, 0.006, 1800.0, "WES lean clay, 22% moisture"),
    ("LETE sand", 0.79, 102.0, 5301.0, 1.3, 31.1, 0.012, 1600.0, "Wong, LETE sand"),
    ("upland sandy loam", 1.10, 74.6, 2080.0, 3.3, 33.7, 0.02, 1500.0, "Wong, upland sandy loam, 51% moisture"),
    ("rubicon sandy loam", 0.66, 6.9, 752.0, 3.7, 29.8, 0.02, 1500.0, "Wong, Rubicon sandy loam, 43% moisture"),
    ("north gower clayey loam", 0.73, 41.6, 2471.0, 6.1, 26.6, 0.02, 1600.0, "Wong, North Gower clayey loam, 46%"),
    ("grenville loam", 1.01, 0.06, 5880.0, 3.1, 29.8, 0.02, 1600.0, "Wong, Grenville loam, 24% moisture"),
    ("snow", 1.6, 4.37, 196.72, 1.03, 19.7, 0.03, 300.0, "U.S. snow (Harrison)"),
    ("swedish snow", 1.44, 10.55, 66.08, 6.0, 20.7, 0.03, 300.0, "Swedish snow"),
)

SOILS: Mapping[str, Soil] = MappingProxyType(
    {
        row[0]: Soil(row[0], row[1], row[2], row[3], row[4], row[5], row[6], row[7], f"{_WONG}: {row[8]}; {_K_ASSUMED}")
        for row in _TABLE
    }
)


def get_soil(name: str) -> Soil:
    """The table soil called ``name`` (case-insensitive, ``_`` or ``-`` may stand for spaces)."""
    key = name.strip().lower().replace("_", " ").replace("-", " ")
    for soil_name, soil in SOILS.items():
        if soil_name.lower() == key:
            return soil
    known = ", ".join(repr(k) for k in SOILS)
    raise SoilError(f"unknown soil {name!r}; known soils: {known}")
