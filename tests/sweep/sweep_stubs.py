"""Cheap deterministic per-run functions for the sweep's scheduling tests (imported by the Dask workers).

They take the plain spec parameters so a real spec drives them: ``max_time_s``
is how long a run sleeps (in tenths: 1.0 -> 0.1 s of wall time), ``speed_mps``
and ``seed`` give the metric; ``speed_mps`` 0.3 raises a VinerowError (a bad
run) and 0.4 a RuntimeError (an unexpected failure, which Dask retries).
"""

from __future__ import annotations

import time
from typing import Any

from vinerow.errors import SimulationError


def echo(params: dict[str, Any]) -> dict[str, Any]:
    time.sleep(0.1 * float(params.get("max_time_s", 0.0)))
    speed = float(params.get("speed_mps", 1.0))
    if speed == 0.3:
        raise SimulationError("the stub cannot drive at 0.3 m/s")
    if speed == 0.4:
        raise RuntimeError("stub crashed")
    seed = int(params["seed"])
    return {"value": speed * 10 + seed, "seed_squared": seed * seed, "coverage": 1.0 - 0.1 * seed,
            "label": "not a number"}
