"""Fuzzing the inputs against the contract: exit 0 with a valid result, or exit 1/2 with one line; never a traceback.

A short run for CI (the whole module well under a minute); ``bench/fuzz.py --minutes N`` runs the same cases
for longer and counts cases, crashes and hangs (docs/reliability.md).
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
from pathlib import Path

import pytest
from fuzzcases import (
    Outcome,
    bag_seed,
    case_bag,
    case_odom,
    case_pcd,
    case_world,
    mutate_bytes,
    mutate_json,
    odom_seed,
    pcd_seeds,
    run_main,
    world_seed,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO.parent / "shared" / "data"
CASE_SECONDS = 20.0  # a generous bound for a loaded CI machine: a hang is minutes, not seconds


def fuzz(examples: int) -> settings:
    return settings(deadline=None, derandomize=True, max_examples=examples,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

_PCD = pcd_seeds(SHARED if SHARED.is_dir() else None)
_ODOM = odom_seed()
_WORLD = world_seed()


def _check(outcome: Outcome, expect_json: bool = True) -> None:
    why = outcome.violation(expect_json)
    assert why is None, why
    assert outcome.seconds < CASE_SECONDS


@fuzz(40)
@given(seed=st.integers(0, 2**32 - 1), which=st.integers(0, 2))
def test_pcd_mutations(tmp_path: Path, seed: int, which: int) -> None:
    outcome, _ = case_pcd(mutate_bytes(_PCD[which], random.Random(seed)), tmp_path)
    _check(outcome)


def test_real_frames_with_lying_headers(tmp_path: Path) -> None:
    real = _PCD[3:] or _PCD[:1]
    for i, data in enumerate(real):
        rnd = random.Random(i)
        for _ in range(4):
            outcome, _ = case_pcd(mutate_bytes(data[:20000] if rnd.random() < 0.5 else data, rnd, steps=2), tmp_path)
            _check(outcome)


@fuzz(40)
@given(seed=st.integers(0, 2**32 - 1))
def test_encoder_log_mutations(tmp_path: Path, seed: int) -> None:
    outcome, _ = case_odom(mutate_bytes(_ODOM, random.Random(seed), steps=6), tmp_path)
    _check(outcome)
    if outcome.rc == 0:
        result = json.loads(outcome.out)
        assert result["used_fraction"] >= 0.5  # never a pose from a mostly unusable log


@fuzz(40)
@given(seed=st.integers(0, 2**32 - 1), raw=st.booleans())
def test_world_mutations(tmp_path: Path, seed: int, raw: bool) -> None:
    rnd = random.Random(seed)
    doc: str | bytes = mutate_json(_WORLD, rnd)
    if raw:  # byte-level damage of the JSON text as well
        doc = mutate_bytes(doc.encode(), rnd)
    outcome, _ = case_world(doc, tmp_path)
    _check(outcome, expect_json=False)


@fuzz(8)
@given(seed=st.integers(0, 2**32 - 1))
def test_bag_mutations(tmp_path: Path, seed: int) -> None:
    outcome, _ = case_bag(mutate_bytes(_BAG(), random.Random(seed), steps=2), tmp_path)
    _check(outcome)


_BAG_CACHE: list[bytes] = []


def _BAG() -> bytes:
    if not _BAG_CACHE:
        _BAG_CACHE.append(bag_seed())
    return _BAG_CACHE[0]


@pytest.mark.parametrize(
    ("argv", "stdin_file", "needle"),
    [
        (["plane", "/dev/zero"], None, "not a regular file"),
        (["odom", "LOG"], b"stamp,RL,RR,FR,FL,mode,steer\n" + b"1_000,1,1,1,1,2wd,0\n" * 5, "no usable log"),
        (["sim", "--out", ""], None, "empty path"),
    ],
)
def test_subprocess_smoke(tmp_path: Path, argv: list[str], stdin_file: bytes | None, needle: str) -> None:
    if stdin_file is not None:
        log = tmp_path / "log.csv"
        log.write_bytes(stdin_file)
        argv = [str(log) if a == "LOG" else a for a in argv]
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    proc = subprocess.run([sys.executable, "-m", "vinerow", *argv], capture_output=True, text=True, timeout=120,
                          env=env, cwd=tmp_path, check=False)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert needle in lines[0]
    assert "Traceback" not in proc.stderr
    assert list(tmp_path.glob("*.json")) == []


def test_sim_on_a_full_disk_leaves_no_half_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A write failing half-way (ENOSPC on the third figure) leaves no folder that looks complete."""
    import errno

    def full(result: object, path: Path) -> None:
        Path(path).write_bytes(b"")  # the 0-byte PNG a full disk leaves
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr("vinerow.io.report.figure_timeline", full)
    out = tmp_path / "run"
    outcome = run_main(["sim", "--scenario", "straight", "--max-time", "0.3", "--no-progress", "--out", str(out)])
    assert outcome.rc == 1
    assert "No space left on device" in outcome.err
    assert not out.exists()
