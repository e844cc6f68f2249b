"""Region minima of a laser scan (thesis B.1 lines 26-36)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vinerow.errors import ConfigError, InputError
from vinerow.perception.laser import REGION_NAMES, THESIS_SLICES, region_minima


def test_minima_per_region_right_to_left() -> None:
    r = np.full(720, 5.0)
    for k, value in enumerate((1.0, 2.0, 3.0, 4.0, 0.5)):
        r[144 * k + 10] = value
    reg = region_minima(r)
    assert [getattr(reg, n) for n in REGION_NAMES] == [1.0, 2.0, 3.0, 4.0, 0.5]
    assert reg.as_dict()["front"] == 3.0


def test_clipped_at_ten_metres_and_inf_nan_count_as_no_return() -> None:
    r = np.full(720, np.inf)
    r[300] = np.nan
    reg = region_minima(r)
    assert reg.front == 10.0
    assert all(v == 10.0 for v in reg.as_dict().values())


def test_faithful_slices_miss_the_border_beams() -> None:
    r = np.full(720, 8.0)
    for _a, b in THESIS_SLICES:
        r[b] = 0.3  # the end index of each listing slice: excluded by Python slicing
    faithful = region_minima(r, faithful=True)
    assert all(v == 8.0 for v in faithful.as_dict().values())
    fixed = region_minima(r)
    assert fixed.right == 0.3  # vinerow covers every beam
    assert fixed.left == 0.3


def test_any_beam_count_in_default_mode() -> None:
    reg = region_minima(np.arange(10, dtype=float) + 1)
    assert (reg.right, reg.left) == (1.0, 9.0)


@pytest.mark.parametrize(
    ("ranges", "faithful"),
    [(np.zeros((2, 720)), False), (np.zeros(4), False), (np.ones(500), True), (-np.ones(720), False), ("abc", False)],
)
def test_bad_scans(ranges, faithful: bool) -> None:
    with pytest.raises(InputError):
        region_minima(ranges, faithful=faithful)


def test_bad_max_range() -> None:
    with pytest.raises(ConfigError):
        region_minima(np.ones(720), max_range_m=math.nan)
