"""Mutation fuzzing of vinerow's inputs against the command-line contract (shared by tests/fuzz and bench/fuzz.py).

The contract (docs/reliability.md): every command on any input ends with exit 0 and a valid result, or
exit 1/2 with ONE line on stderr; never a traceback, never an exception out of ``main``, never more than
the documented time.  Each input kind has seeds (small files made here, and the real PCD frames of
../shared/data when present) and mutations: byte flips, truncation, duplicated or deleted chunks, header
lies, type changes, huge and tiny numbers.
"""

from __future__ import annotations

import contextlib
import io
import json
import random
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

NASTY_NUMBERS = ("0", "-1", "1e308", "-1e308", "1e-308", "1e12", "4294967296", "9223372036854775808", "nan", "inf",
                 "-inf", "1_000", "0x10", "", " ", "1e", "3.5", "-0", "+7", "١", "99999999999999999999999")
NASTY_JSON: tuple[Any, ...] = (0, -1, 1e308, -1e308, 1e-308, 1e-9, 1e300, True, False, None, "x", [], {}, [[0, 0]],
                               2**64, -(2**63), 0.5)


@dataclass
class Outcome:
    rc: int | None  # None: an exception escaped main
    out: str
    err: str
    seconds: float
    error: str = ""

    def violation(self, expect_json: bool) -> str | None:
        """Why this run breaks the contract, or None."""
        if self.rc is None:
            return f"exception out of main: {self.error}"
        if "Traceback" in self.err:
            return "traceback on stderr"
        if "Warning:" in self.err or "RuntimeWarning" in self.err:  # numpy/Python warnings leaking to the user
            return f"warning on stderr: {self.err[:200]!r}"
        if self.rc == 0:
            if expect_json:
                try:
                    json.loads(self.out)
                except ValueError:
                    return "exit 0 without one valid JSON object on stdout"
            return None
        if self.rc in (1, 2, 130):
            # the first run's "compiling kernels" notice is progress, not part of the error
            lines = [ln for ln in self.err.splitlines() if ln.strip() and "compiling kernels (first run" not in ln]
            if len(lines) != 1:
                return f"exit {self.rc} with {len(lines)} lines on stderr: {self.err[:300]!r}"
            return None
        return f"unexpected exit status {self.rc}"


def run_main(argv: list[str]) -> Outcome:
    """``vinerow.cli.main(argv)`` in-process with stdout and stderr captured."""
    from vinerow.cli import main

    out, err = io.StringIO(), io.StringIO()
    start = time.perf_counter()
    rc: int | None
    error = ""
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except SystemExit as exc:  # argparse
            rc = exc.code if isinstance(exc.code, int) else 2
        except BaseException as exc:
            rc, error = None, f"{type(exc).__name__}: {exc}"[:300]
    return Outcome(rc, out.getvalue(), err.getvalue(), time.perf_counter() - start, error)


# ---- byte mutations ----------------------------------------------------------------------------------------------

def _numbers_in(data: bytes) -> list[re.Match[bytes]]:
    head = data[:4096]
    return list(re.finditer(rb"-?[0-9]+(?:\.[0-9]+)?(?:e[+-]?[0-9]+)?", head))


def mutate_bytes(data: bytes, rnd: random.Random, steps: int = 3) -> bytes:
    """A few random edits: byte flips, truncation, chunk duplication/deletion, a number replaced by a nasty one."""
    buf = bytearray(data)
    for _ in range(rnd.randint(1, steps)):
        op = rnd.randrange(7)
        if not buf:
            buf += b"\n"
        if op == 0:  # flip bytes
            for _ in range(rnd.randint(1, 8)):
                buf[rnd.randrange(len(buf))] = rnd.randrange(256)
        elif op == 1:  # truncate
            del buf[rnd.randrange(len(buf)):]
        elif op == 2:  # duplicate a chunk
            a = rnd.randrange(len(buf))
            b = min(len(buf), a + rnd.randint(1, 200))
            buf[a:a] = buf[a:b]
        elif op == 3:  # delete a chunk
            a = rnd.randrange(len(buf))
            del buf[a:a + rnd.randint(1, 200)]
        else:  # a number (header value, count, coordinate) replaced by a huge, tiny or non-number
            nums = _numbers_in(bytes(buf))
            if nums:
                m = rnd.choice(nums)
                buf[m.start():m.end()] = rnd.choice(NASTY_NUMBERS).encode()
    return bytes(buf)


# ---- JSON mutations (world files) --------------------------------------------------------------------------------

_DEEP = "__vinerow_fuzz_deep__"


def _paths(obj: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if len(prefix) > 8:
        return out
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj[:6]):
            out += _paths(v, (*prefix, i))
    return out


def mutate_json(obj: Any, rnd: random.Random, steps: int = 3) -> str:
    """The text of a JSON document with values replaced, deleted or deeply nested (type changes, huge and tiny
    numbers)."""
    doc = json.loads(json.dumps(obj))
    for _ in range(rnd.randint(1, steps)):
        path = rnd.choice(_paths(doc)[1:] or [()])
        if not path:
            continue
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        key = path[-1]
        op = rnd.randrange(5)
        if op == 0 and isinstance(parent, dict):
            del parent[key]
        elif op == 1:
            depth = rnd.choice((3, 50, 3000, 100_000))
            parent[key] = f"{_DEEP}{depth}"
        elif op == 2 and isinstance(parent[key], list) and parent[key]:
            parent[key] = json.loads(json.dumps(parent[key] * rnd.choice((2, 50))))  # copies, no shared lists
        else:
            parent[key] = json.loads(json.dumps(rnd.choice(NASTY_JSON)))
    text = json.dumps(doc)
    return re.sub(f'"{_DEEP}([0-9]+)"', lambda m: "[" * int(m.group(1)) + "0" + "]" * int(m.group(1)), text)


# ---- seeds -------------------------------------------------------------------------------------------------------

def pcd_seeds(shared: Path | None) -> list[bytes]:
    from vinerow.io.pcd import write_pcd

    rng = np.random.default_rng(3)
    x, y = np.meshgrid(np.linspace(-0.3, 0.3, 16), np.linspace(-0.4, 0.2, 12))
    wall = np.stack([x, y, 0.6 + 0.1 * x + rng.normal(0, 0.002, x.shape)], axis=-1)
    seeds = []
    tmp = Path(_tmpdir()) / "seed.pcd"
    for enc in ("ascii", "binary", "binary_compressed"):
        write_pcd(tmp, wall, enc)
        seeds.append(tmp.read_bytes())
    if shared is not None and shared.is_dir():
        seeds += [p.read_bytes() for p in sorted(shared.glob("*.pcd"))]
    return seeds


def odom_seed(n: int = 60) -> bytes:
    rows = ["stamp,RL,RR,FR,FL,mode,steer"]
    modes = ("2wd", "4wd", "side", "circ")
    for i in range(n):
        c = 40 * i
        rows.append(f"{1700000000 + 0.1 * i:.6f},{c},{c + 1},{c},{c - 1},{modes[(i // 15) % 4]},{0.5 if i % 3 else 0}")
    return ("\n".join(rows) + "\n").encode()


def world_seed() -> dict[str, Any]:
    from vinerow.sim.world import block_spec, spec_to_dict

    return spec_to_dict(block_spec(seed=1, rows=2, length_m=8.0, curvature_m=0.3))


def bag_seed() -> bytes:
    from vinerow.io.bags import write_cloud_bag

    x, y = np.meshgrid(np.linspace(-0.3, 0.3, 20), np.linspace(-0.4, 0.2, 15))
    cloud = np.stack([x, y, 0.6 + 0.1 * x], axis=-1).astype(np.float32)
    path = write_cloud_bag(Path(_tmpdir()) / "seed.bag", [(1.0, cloud), (1.1, cloud)])
    return Path(path).read_bytes()


_TMP: list[str] = []


def _tmpdir() -> str:
    import tempfile

    if not _TMP:
        _TMP.append(tempfile.mkdtemp(prefix="vinerow-fuzz-"))
    return _TMP[0]


# ---- one case per kind -------------------------------------------------------------------------------------------

def case_pcd(data: bytes, folder: Path) -> tuple[Outcome, bool]:
    path = folder / "case.pcd"
    path.write_bytes(data)
    return run_main(["plane", str(path), "--json"]), True


def case_odom(data: bytes, folder: Path) -> tuple[Outcome, bool]:
    path = folder / "case.csv"
    path.write_bytes(data)
    return run_main(["odom", str(path), "--json"]), True


def case_world(doc: str | bytes, folder: Path) -> tuple[Outcome, bool]:
    """The world loader at library level (a sim run per case would be minutes): World or InvalidWorld only."""
    from vinerow.errors import VinerowError
    from vinerow.sim.world import load_world

    path = folder / "case.json"
    path.write_bytes(doc.encode() if isinstance(doc, str) else doc)
    start = time.perf_counter()
    try:
        load_world(path)
        return Outcome(0, "{}", "", time.perf_counter() - start), True
    except VinerowError as exc:
        return Outcome(2, "", f"vinerow sim: error: {exc}\n", time.perf_counter() - start), True
    except BaseException as exc:
        return Outcome(None, "", "", time.perf_counter() - start, f"{type(exc).__name__}: {exc}"[:300]), True


def case_bag(data: bytes, folder: Path) -> tuple[Outcome, bool]:
    path = folder / "case.bag"
    path.write_bytes(data)
    return run_main(["replay", str(path), "--json", "--no-progress", "--out", str(folder / "out")]), True


KINDS: dict[str, Callable[[Any, Path], tuple[Outcome, bool]]] = {
    "pcd": case_pcd, "odom": case_odom, "world": case_world, "bag": case_bag,
}
