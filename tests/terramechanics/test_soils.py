"""The soil table: sources, units, lookup, validation of custom soils."""

from __future__ import annotations

import math

import pytest

from vinerow.errors import SoilError
from vinerow.terramechanics.soils import SOILS, Soil, get_soil


def test_table_has_the_soils_the_issue_names() -> None:
    for name in ("dry sand", "sandy loam", "clayey soil", "LETE sand", "snow"):
        assert name in SOILS
        assert "Wong" in SOILS[name].source


def test_wong_values_and_si_conversion() -> None:
    sand = get_soil("dry sand")  # Wong (2008), ch. 2 terrain values, LLL dry sand
    assert (sand.n, sand.kc_kN_per_m_n1, sand.kphi_kN_per_m_n2, sand.c_kPa, sand.phi_deg) == (
        1.1,
        0.99,
        1528.43,
        1.04,
        28.0,
    )
    assert sand.kc_si == pytest.approx(990.0)
    assert sand.kphi_si == pytest.approx(1528430.0)
    assert sand.c_pa == pytest.approx(1040.0)
    assert sand.phi_rad == pytest.approx(math.radians(28.0))
    assert sand.pressure_modulus(0.1) == pytest.approx(990.0 / 0.1 + 1528430.0)


def test_lookup_is_forgiving_about_case_and_separators() -> None:
    assert get_soil("lete_sand") is SOILS["LETE sand"]
    assert get_soil("Sandy-Loam") is SOILS["sandy loam"]


def test_unknown_soil_lists_known_names() -> None:
    with pytest.raises(SoilError, match=r"known soils: .*dry sand"):
        get_soil("moon dust")


def test_custom_soil_from_params() -> None:
    soil = Soil.from_params(0.8, 10.0, 1000.0, 2.0, 30.0, 0.02, name="mine")
    assert soil.name == "mine"
    assert soil.source == "custom parameters"


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("n", 0.0),
        ("n", -1.0),
        ("n", math.nan),
        ("kc_kN_per_m_n1", -1.0),
        ("c_kPa", -0.1),
        ("phi_deg", 75.0),
        ("K_m", 0.0),
        ("density_kg_m3", -5.0),
    ],
)
def test_bad_soil_parameters_raise(field: str, value: float) -> None:
    params = {"n": 0.8, "kc_kN_per_m_n1": 10.0, "kphi_kN_per_m_n2": 1000.0, "c_kPa": 2.0, "phi_deg": 30.0, "K_m": 0.02}
    params[field] = value
    density = params.pop("density_kg_m3", 1600.0) if field == "density_kg_m3" else 1600.0
    with pytest.raises(SoilError):
        Soil.from_params(**params, density_kg_m3=density)


def test_soil_without_strength_or_stiffness_raises() -> None:
    with pytest.raises(SoilError, match="both be zero"):
        Soil.from_params(0.8, 0.0, 0.0, 2.0, 30.0, 0.02)
    with pytest.raises(SoilError, match="both be zero"):
        Soil.from_params(0.8, 1.0, 10.0, 0.0, 0.0, 0.02)
