"""``vinerow sweep``: a grid or random draw of simulator runs on Dask, resumable, with a summary over seeds.

A sweep is a spec (:mod:`vinerow.sweep.spec`: scenarios or world files,
seeds, controllers, filters, speeds and any config field by its dotted name),
run as one Dask task per run (:mod:`vinerow.sweep.execute`: a LocalCluster on
this machine or an existing scheduler), recorded one line per finished run in
``DIR/runs.jsonl`` (:mod:`vinerow.sweep.store`) and summarized over seeds in
``DIR/summary.json`` and ``DIR/summary.html`` (:mod:`vinerow.sweep.summary`).
The unit sits above ``io`` (it runs simulations and writes files) and below
``cli``; docs/sweep.md describes the format, the commands and the Slurm set-up.
"""

from __future__ import annotations

from vinerow.sweep.execute import SweepOutcome, SweepPlan, connect, execute, plan_sweep, run_sweep
from vinerow.sweep.spec import Run, SweepSpec, expand, load_spec, parse_spec, run_id
from vinerow.sweep.task import run_task, simulate, warm_up

__all__ = [
    "Run",
    "SweepOutcome",
    "SweepPlan",
    "SweepSpec",
    "connect",
    "execute",
    "expand",
    "load_spec",
    "parse_spec",
    "plan_sweep",
    "run_id",
    "run_sweep",
    "run_task",
    "simulate",
    "warm_up",
]
