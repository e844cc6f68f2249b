"""vinerow.checks: each check returns the plain value or raises the named error class with the field's name."""

from __future__ import annotations

import enum
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from vinerow.checks import (
    check_choice,
    check_finite,
    check_in_range,
    check_instance,
    check_integer,
    check_number,
    check_optional_positive,
    check_positive,
)
from vinerow.errors import ConfigError, InvalidWorld


class Colour(enum.StrEnum):
    RED = "red"


@given(st.floats(min_value=1e-300, max_value=1e300))
def test_positive_accepts_every_positive_finite_float(value: float) -> None:
    assert check_positive(value, "x") == value


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, -math.inf, True, "1", None, [1.0]])
def test_positive_refuses(bad: object) -> None:
    with pytest.raises(ConfigError, match=r"^speed_mps must be"):
        check_positive(bad, "speed_mps")


def test_allow_zero_and_error_class() -> None:
    assert check_positive(0, "x", allow_zero=True) == 0.0
    assert isinstance(check_positive(3, "x"), float)
    with pytest.raises(InvalidWorld, match=r"rows\.length_m"):
        check_positive(-1, "rows.length_m", InvalidWorld)


def test_number_and_finite() -> None:
    assert math.isnan(check_number(math.nan, "x"))
    with pytest.raises(ConfigError, match="must be a number"):
        check_number(False, "x")
    with pytest.raises(ConfigError, match="finite"):
        check_finite(math.inf, "x")
    assert check_finite(-2, "x") == -2.0


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_in_range_is_the_closed_interval(value: float) -> None:
    inside = math.isfinite(value) and 0.0 <= value <= 1.0
    if inside:
        assert check_in_range(value, "p", 0.0, 1.0) == value
    else:
        with pytest.raises(ConfigError, match=r"p must be in \[0, 1\]"):
            check_in_range(value, "p", 0.0, 1.0)


def test_in_range_open_ends() -> None:
    with pytest.raises(ConfigError, match=r"\(0, 90\]"):
        check_in_range(0.0, "tilt", 0.0, 90.0, low_open=True)
    assert check_in_range(90.0, "tilt", 0.0, 90.0, low_open=True) == 90.0
    with pytest.raises(ConfigError, match=r"\[0, 1\)"):
        check_in_range(1.0, "p", 0.0, 1.0, high_open=True)


@pytest.mark.parametrize("bad", [2.0, True, "3", None])
def test_integer_refuses_non_integers(bad: object) -> None:
    with pytest.raises(ConfigError, match="n must be an integer"):
        check_integer(bad, "n")


def test_integer_bounds() -> None:
    assert check_integer(3, "n", minimum=3, maximum=3) == 3
    with pytest.raises(ConfigError, match=">= 3"):
        check_integer(2, "n", minimum=3)
    with pytest.raises(ConfigError, match="<= 9"):
        check_integer(10, "n", maximum=9)


def test_choice_matches_enum_values_and_names_the_options() -> None:
    assert check_choice("red", "colour", tuple(Colour)) == "red"
    with pytest.raises(ConfigError, match="colour must be one of red, got 'blue'"):
        check_choice("blue", "colour", tuple(Colour))


def test_instance_and_optional() -> None:
    assert check_instance(3, "n", int) == 3
    with pytest.raises(ConfigError, match="n must be a str, got int"):
        check_instance(3, "n", str)
    assert check_optional_positive(None, "x") is None
    with pytest.raises(ConfigError):
        check_optional_positive(0.0, "x")
