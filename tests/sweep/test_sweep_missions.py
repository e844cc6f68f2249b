"""bench/missions.py on the sweep: one spec per role, the run ids its table looks records up by, bad plans refused."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import pytest

from vinerow.errors import ConfigError, InputError
from vinerow.sweep import parse_spec, plan_sweep

BENCH = Path(__file__).resolve().parents[2] / "bench" / "missions.py"


@pytest.fixture(scope="module")
def missions() -> Any:
    spec = importlib.util.spec_from_file_location("bench_missions_sweep", BENCH)
    assert spec is not None
    assert spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_one_spec_per_role_and_the_plan_has_every_job(missions: Any, tmp_path: Path) -> None:
    args = missions.build_parser().parse_args(["--scenario", "block_gaps", "--seeds", "0-2", "--max-time", "5",
                                               "--baseline", "--reference", "block"])
    jobs = missions.make_jobs(args)
    specs = missions.job_specs(jobs)
    assert len(specs) == 3
    assert specs[0].parameters == {"scenario": "block_gaps", "max_time_s": 5.0}
    assert specs[1].parameters == {"scenario": "block", "max_time_s": 5.0}
    assert specs[2].parameters == {"scenario": "default", "controller": "thesis", "filter": "none"}
    plan = plan_sweep(specs, tmp_path / "out")
    assert [r.id for r in plan.runs] == [missions.job_key(j) for j in jobs]
    assert len(plan.todo) == 9
    assert missions.job_params(jobs[0]) == {"scenario": "block_gaps", "max_time_s": 5.0, "seed": 0}


def test_specs_of_one_sweep_agree_on_retries(tmp_path: Path) -> None:
    a = parse_spec({"parameters": {"scenario": "straight"}})
    b = parse_spec({"parameters": {"scenario": "curved"}, "retries": 0})
    with pytest.raises(ConfigError, match="same retries"):
        plan_sweep([a, b], tmp_path)
    with pytest.raises(InputError, match="no spec"):
        plan_sweep([], tmp_path)


def test_an_output_file_is_refused_before_any_run(missions: Any, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "old.jsonl"
    f.write_text("{}\n")
    assert missions.main(["--seeds", "0", "--out", str(f)]) == 2
    assert "--out" in capsys.readouterr().err
