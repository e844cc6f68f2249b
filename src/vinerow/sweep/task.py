"""One sweep run on a worker: the default runner (a closed-loop simulation) and the wrapper that times it.

A *runner* is any picklable function ``params -> metrics`` (a dict): the
default :func:`simulate` runs a scenario; tests and other studies pass their
own.  :func:`run_task` is what a Dask worker executes: it calls the runner and
returns the run's record (``status`` ``"ok"`` with the metrics and the wall
time, or ``"failed"`` with the error).  A :class:`~vinerow.errors.VinerowError`
is a property of the parameters (a world the config cannot follow, an
impossible setting) and is recorded at once; any other exception propagates,
so Dask retries the task (``retries=`` on submit) before the client records it.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

from vinerow.errors import VinerowError
from vinerow.io.jsonable import to_jsonable
from vinerow.sweep.family import base_world_spec, has_own_world
from vinerow.sweep.overrides import apply_overrides, check_override, replace_path, split_overrides

Runner = Callable[[dict[str, Any]], Mapping[str, Any]]


def error_text(exc: BaseException) -> str:
    """``Type: message`` of an exception, on one line."""
    message = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {message}" if message else type(exc).__name__


def run_task(runner: Runner, params: dict[str, Any]) -> dict[str, Any]:
    """Run one set of parameters; the record's ``status``, ``metrics``, ``wall_s``, ``cpu_s`` and ``error``.

    ``cpu_s`` is the worker process's CPU time over the run: beside ``wall_s``
    it shows how much of the wall time the run waited for a busy core.
    """
    start, cpu = time.perf_counter(), time.process_time()
    try:
        metrics = runner(dict(params))
    except VinerowError as exc:
        return {"status": "failed", "metrics": None, "wall_s": time.perf_counter() - start,
                "cpu_s": time.process_time() - cpu, "error": error_text(exc)}
    return {"status": "ok", "metrics": to_jsonable(dict(metrics)), "wall_s": time.perf_counter() - start,
            "cpu_s": time.process_time() - cpu, "error": None}


def warm_up() -> float:
    """A 1 s simulation of ``straight``: loads (or compiles) the numba kernels in this process; its wall time."""
    start = time.perf_counter()
    simulate({"scenario": "straight", "seed": 0, "max_time_s": 1.0})
    return time.perf_counter() - start


def simulate(params: dict[str, Any]) -> dict[str, Any]:
    """The default runner: a scenario's closed-loop run with the parameters of a sweep run; its metrics.

    It is :func:`vinerow.sim.scenarios.run_scenario` with the ``camera.*``
    fields applied to the scenario's camera, the world from ``world_file`` or
    the ``block.*`` family with the ``world.*`` fields applied, and the
    ``pipeline.*`` and ``loop.*`` fields given to run_scenario's
    ``edit_pipeline`` and ``edit_loop`` hooks (no hook without such fields).
    """
    from vinerow.sim.scenarios import get_scenario, run_scenario
    from vinerow.sim.world import World

    name = params.get("scenario", "default")
    seed = int(params["seed"])
    sc = get_scenario(name)
    groups = split_overrides(params)
    world = None
    if has_own_world(params):
        world = World.from_spec(apply_overrides(base_world_spec(params, seed), groups["world"], "world"))
    camera = apply_overrides(sc.camera, groups["camera"], "camera") if groups["camera"] else None
    edit_pipeline = functools.partial(_pipeline_config, overrides=groups["pipeline"]) if groups["pipeline"] else None
    edit_loop = functools.partial(apply_overrides, overrides=groups["loop"], root="loop") if groups["loop"] else None
    result = run_scenario(name, seed, controller=params.get("controller"), filter_name=params.get("filter"),
                          speed_mps=params.get("speed_mps"), world=world, camera=camera,
                          max_time_s=params.get("max_time_s"), edit_pipeline=edit_pipeline, edit_loop=edit_loop)
    return dict(result.metrics)


def _pipeline_config(config: Any, overrides: Mapping[str, Any]) -> Any:
    """The overrides applied to a built PipelineConfig; ``pipeline.tracking.*`` reaches the mission's tracking too."""
    out = apply_overrides(config, overrides, "pipeline")
    if out.mission is None:
        return out
    tracking = out.mission.tracking
    for name, raw in overrides.items():
        if name.startswith("pipeline.tracking."):
            path = name.split(".")[2:]
            tracking = replace_path(tracking, path, check_override(name, raw), "pipeline.mission.tracking")
    return replace(out, mission=replace(out.mission, tracking=tracking))
