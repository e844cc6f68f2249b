"""Long fuzz runs of vinerow's inputs against the command-line contract (docs/reliability.md).

    PYTHONPATH=src python bench/fuzz.py --minutes 3                  # every kind, 3 minutes each
    PYTHONPATH=src python bench/fuzz.py --kinds pcd odom --minutes 10 --save fuzz-failures/

Each case mutates a seed (byte flips, truncation, duplicated or deleted chunks, header numbers replaced by
huge, tiny or non-numbers; world files: values replaced by other types, deleted or nested deeply) and runs the
command in-process (``plane --json``, ``odom --json``, the world loader, ``replay --json``).  A crash is a
contract violation (an exception out of main, a traceback, exit 0 without valid JSON, an error of more than
one line); a hang is a case over --case-seconds.  Prints one JSON line per kind: cases, crashes, hangs, the
slowest case and the peak resident memory.  The same cases run briefly in tests/fuzz.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import resource
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "fuzz"))

import fuzzcases as fc


def _input(kind: str, rnd: random.Random, seeds: dict[str, object]) -> bytes | str:
    if kind == "pcd":
        pcd = seeds["pcd"]
        assert isinstance(pcd, list)
        return fc.mutate_bytes(rnd.choice(pcd), rnd)
    if kind == "odom":
        return fc.mutate_bytes(fc.odom_seed(), rnd, steps=6)
    if kind == "world":
        text = fc.mutate_json(seeds["world"], rnd)
        return fc.mutate_bytes(text.encode(), rnd) if rnd.random() < 0.3 else text
    bag = seeds["bag"]
    assert isinstance(bag, bytes)
    return fc.mutate_bytes(bag, rnd, steps=2)


def fuzz_kind(kind: str, minutes: float, case_seconds: float, seed: int, save: Path | None) -> dict[str, object]:
    shared = Path(os.environ.get("VINEROW_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
    seeds: dict[str, object] = {"pcd": fc.pcd_seeds(shared if shared.is_dir() else None), "world": fc.world_seed()}
    if kind == "bag":
        seeds["bag"] = fc.bag_seed()
    rnd = random.Random(seed)
    cases = crashes = hangs = 0
    slowest = 0.0
    first: list[str] = []
    end = time.monotonic() + 60.0 * minutes
    with tempfile.TemporaryDirectory(prefix="vinerow-fuzz-") as tmp:
        folder = Path(tmp)
        while time.monotonic() < end:
            data = _input(kind, rnd, seeds)
            outcome, expect_json = fc.KINDS[kind](data, folder)
            cases += 1
            slowest = max(slowest, outcome.seconds)
            why = outcome.violation(expect_json and kind != "world")
            if outcome.seconds > case_seconds:
                hangs += 1
                why = why or f"took {outcome.seconds:.1f} s"
            if why is not None:
                crashes += why is not None and outcome.seconds <= case_seconds
                if len(first) < 5:
                    first.append(why[:200])
                if save is not None:
                    save.mkdir(parents=True, exist_ok=True)
                    raw = data.encode() if isinstance(data, str) else data
                    (save / f"{kind}-{cases}.bin").write_bytes(raw)
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"kind": kind, "minutes": minutes, "cases": cases, "crashes": crashes, "hangs": hangs,
            "slowest_s": round(slowest, 3), "peak_rss_mib": round(peak_mib), "first_failures": first}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--minutes", type=float, default=1.0, help="minutes per kind (default 1)")
    parser.add_argument("--kinds", nargs="+", default=list(fc.KINDS), choices=list(fc.KINDS))
    parser.add_argument("--case-seconds", type=float, default=10.0, help="a case slower than this is a hang")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--save", type=Path, default=None, help="folder for the inputs that broke the contract")
    args = parser.parse_args(argv)
    failed = False
    for kind in args.kinds:
        report = fuzz_kind(kind, args.minutes, args.case_seconds, args.seed, args.save)
        print(json.dumps(report), flush=True)
        failed |= bool(report["crashes"] or report["hangs"])
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
