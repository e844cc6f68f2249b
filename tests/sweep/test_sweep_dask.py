"""Sweeps on real Dask clusters (127.0.0.1 only): a LocalCluster, and a separate scheduler + workers of which one is
SIGKILLed mid-sweep.  The scheduling tests use the cheap stub runner (sweep_stubs.echo); one runs real simulations
through the command line."""

from __future__ import annotations

import json
import os
import signal
import socket
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pytest
import sweep_stubs
import yaml

from conftest import DaskPair
from vinerow.cli import main
from vinerow.errors import InputError
from vinerow.sweep import connect, run_sweep
from vinerow.sweep.store import read_records


def _spec(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "spec.yaml"
    path.write_text(text)
    return path


def _lines(out: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines()]


def test_local_cluster_records_every_run_once_and_resumes(local_client: Any, tmp_path: Path) -> None:
    spec = _spec(tmp_path, "seeds: {count: 6}\nparameters:\n  speed_mps: [0.5, 0.6]\n  max_time_s: 0.5\n")
    out = tmp_path / "out"
    first = run_sweep(spec, out, client=local_client, runner=sweep_stubs.echo)
    assert (first.runs, first.ran, first.skipped, first.failed) == (12, 12, 0, 0)
    lines = _lines(out)
    assert len(lines) == 12
    assert len({r["id"] for r in lines}) == 12
    for r in lines:
        assert r["status"] == "ok"
        assert r["wall_s"] > 0
        assert r["metrics"]["value"] == pytest.approx(r["params"]["speed_mps"] * 10 + r["params"]["seed"])
    again = run_sweep(spec, out, client=local_client, runner=sweep_stubs.echo)
    assert (again.ran, again.skipped) == (0, 12)
    assert len(_lines(out)) == 12
    _spec(tmp_path, "seeds: {count: 8}\nparameters:\n  speed_mps: [0.5, 0.6]\n  max_time_s: 0.5\n")
    more = run_sweep(spec, out, client=local_client, runner=sweep_stubs.echo)
    assert (more.runs, more.ran, more.skipped) == (16, 4, 12)
    assert len({r["id"] for r in _lines(out)}) == len(_lines(out)) == 16
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ok"] == 16
    assert summary["configurations"][0]["metrics"]["value"]["n"] == 8


def test_several_specs_are_one_sweep_and_summary_false_writes_no_summary(local_client: Any, tmp_path: Path) -> None:
    from vinerow.sweep import parse_spec

    a = parse_spec({"seeds": [0, 1], "parameters": {"speed_mps": 0.5, "max_time_s": 0.5}})
    b = parse_spec({"seeds": [1, 2, 3], "parameters": {"speed_mps": 0.6}})
    out = tmp_path / "out"
    outcome = run_sweep([a, b], out, client=local_client, runner=sweep_stubs.echo, summary=False)
    assert (outcome.runs, outcome.ran, outcome.failed) == (5, 5, 0)
    assert outcome.summary_json is None
    assert outcome.as_dict()["summary"] is None
    assert not (out / "summary.json").exists()
    assert sorted((r["params"]["speed_mps"], r["params"]["seed"]) for r in _lines(out)) == [
        (0.5, 0), (0.5, 1), (0.6, 1), (0.6, 2), (0.6, 3)]
    assert len(json.loads((out / "spec.json").read_text())["specs"]) == 2
    again = run_sweep([a, b], out, client=local_client, runner=sweep_stubs.echo)
    assert (again.ran, again.skipped) == (0, 5)
    assert json.loads((out / "summary.json").read_text())["ok"] == 5


def test_failed_runs_are_recorded_and_the_sweep_goes_on(local_client: Any, tmp_path: Path) -> None:
    spec = _spec(tmp_path, "retries: 1\nseeds: [0, 1]\nparameters:\n  speed_mps: [0.3, 0.4, 0.5]\n")
    out = tmp_path / "out"
    outcome = run_sweep(spec, out, client=local_client, runner=sweep_stubs.echo)
    assert (outcome.ran, outcome.failed) == (6, 4)
    by_speed: dict[float, set[str]] = {}
    for r in _lines(out):
        by_speed.setdefault(r["params"]["speed_mps"], set()).add(r["error"] or "ok")
    assert by_speed == {0.3: {"SimulationError: the stub cannot drive at 0.3 m/s"},
                        0.4: {"RuntimeError: stub crashed"}, 0.5: {"ok"}}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failed"] == 4
    assert sorted(f["error"] for f in summary["failures"]) == ["RuntimeError: stub crashed",
                                                               "SimulationError: the stub cannot drive at 0.3 m/s"]


def test_a_real_simulation_sweep_through_the_command_line(local_client: Any, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    spec = _spec(tmp_path, "seeds: [0]\nparameters:\n  scenario: straight\n  max_time_s: 1.0\n"
                           "  camera.dropout: 0.05\n  loop.odometry: truth\n")
    out = tmp_path / "out"
    rc = main(["sweep", str(spec), "--out", str(out), "--scheduler", local_client.scheduler.address, "--json"])
    result = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert (result["runs"], result["ran"], result["failed"]) == (1, 1, 0)
    (record,) = read_records(out / "runs.jsonl")
    assert record["params"] == {"scenario": "straight", "max_time_s": 1.0, "camera.dropout": 0.05,
                                "loop.odometry": "truth", "seed": 0}
    assert record["metrics"]["scenario"] == "straight"
    assert record["metrics"]["odometry"] == "truth"
    assert record["metrics"]["sim_time_s"] == pytest.approx(1.0, abs=0.05)
    assert record["metrics"]["collisions"] == 0
    assert Path(result["summary_html"]).is_file()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_unreachable_scheduler_is_one_line_within_seconds(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    address = f"tcp://127.0.0.1:{_free_port()}"
    start = time.monotonic()
    with pytest.raises(InputError, match="cannot reach a Dask scheduler within 2 s"), connect(address, timeout_s=2.0):
        pass
    spec = _spec(tmp_path, "parameters:\n  scenario: straight\n")
    rc = main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--scheduler", address, "--connect-timeout", "2"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1
    assert "cannot reach a Dask scheduler" in err
    assert time.monotonic() - start < 20.0  # two attempts of 2 s each, far below the 10 s each may take


@pytest.mark.parametrize(("spec_text", "out_name", "text"), [
    ("parameters:\n  camera.nope: 1\n", "out", "CameraConfig has no field 'nope'"),
    ("parameters:\n  camera.dropout: lots\n", "out", "must be float"),
    ("parameters:\n  scenario: []\n", "out", "empty"),
    ("parameters:\n  scenario: straight\n", "a-file/out", "cannot write there"),
])
def test_bad_input_is_one_line_exit_2_before_any_run(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                     spec_text: str, out_name: str, text: str) -> None:
    (tmp_path / "a-file").write_text("x")
    spec = _spec(tmp_path, spec_text)
    rc = main(["sweep", str(spec), "--out", str(tmp_path / out_name)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.count("\n") == 1
    assert text in err
    assert not (tmp_path / out_name / "runs.jsonl").exists()


def test_separate_scheduler_survives_a_killed_worker(dask_pair: DaskPair, tmp_path: Path) -> None:
    from distributed import Client

    spec = _spec(tmp_path, yaml.safe_dump({"seeds": {"count": 10},
                                           "parameters": {"speed_mps": [0.5, 0.6], "max_time_s": 3.0}}))
    out = tmp_path / "out"
    with Client(dask_pair.address, timeout=30) as client:
        client.wait_for_workers(2, timeout=120)
    victim = dask_pair.workers[0]
    seen: list[Mapping[str, Any]] = []

    def kill_after_two(record: Mapping[str, Any]) -> None:
        seen.append(record)
        if len(seen) == 2:
            os.killpg(victim.pid, signal.SIGKILL)  # the nanny and its worker process, mid-sweep

    outcome = run_sweep(spec, out, scheduler=dask_pair.address, runner=sweep_stubs.echo, on_record=kill_after_two)
    assert victim.poll() is not None
    assert (outcome.runs, outcome.ran, outcome.failed) == (20, 20, 0)
    lines = _lines(out)
    assert len(lines) == 20
    assert len({r["id"] for r in lines}) == 20
    assert all(r["status"] == "ok" for r in lines)


def test_interrupted_sweep_keeps_its_records_and_resumes(local_client: Any, tmp_path: Path) -> None:
    spec = _spec(tmp_path, "seeds: {count: 8}\nparameters:\n  speed_mps: 0.5\n  max_time_s: 2.0\n")
    out = tmp_path / "out"
    seen: list[Mapping[str, Any]] = []

    def ctrl_c_after_two(record: Mapping[str, Any]) -> None:
        seen.append(record)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, client=local_client, runner=sweep_stubs.echo, on_record=ctrl_c_after_two)
    assert len(_lines(out)) == 2
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["done"], summary["pending"]) == (2, 6)
    rest = run_sweep(spec, out, client=local_client, runner=sweep_stubs.echo)
    assert (rest.ran, rest.skipped) == (6, 2)
    assert len({r["id"] for r in _lines(out)}) == len(_lines(out)) == 8
