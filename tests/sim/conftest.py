"""The soft-soil experiment harness lives in bench/ (bench/soil_study.py); its tests import it as ``soil_study``."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

_PATH = Path(__file__).resolve().parents[2] / "bench" / "soil_study.py"

if "soil_study" not in sys.modules:
    _spec = importlib.util.spec_from_file_location("soil_study", _PATH)
    assert _spec is not None
    assert _spec.loader is not None
    _module = importlib.util.module_from_spec(_spec)
    sys.modules["soil_study"] = _module
    _spec.loader.exec_module(_module)
