"""Shared pytest fixtures: the real PCL frames (``shared_data``, from tests/shared_data.py), a seeded generator."""

from __future__ import annotations

import os

import numpy as np
import pytest

from shared_data import shared_data  # noqa: F401 - the fixture: ../shared/data, a download, or a skip

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)
