"""``DIR/runs.jsonl``: one JSON object per finished run, appended and flushed by the client process only.

A record::

    {"id": "3f2a...", "params": {"scenario": "straight", "seed": 0, ...}, "status": "ok" | "failed",
     "metrics": {...} | null, "wall_s": 2.31 | null, "cpu_s": 2.2 | null, "error": null | "Type: message",
     "finished": "2026-...Z"}

Reading tolerates a last line cut short (the client killed while writing it):
it is ignored, and :class:`RunStore` cuts it off before appending, so the next
record starts on its own line.  A record whose id is already in the file is
never written again.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any

from vinerow.errors import InputError
from vinerow.io import atomic
from vinerow.io.jsonable import to_jsonable

RUNS_FILE = "runs.jsonl"


def prepare_out_dir(path: Path) -> Path:
    """Create the output folder and prove a file can be written in it; InputError (one line) if not."""
    path = atomic.prepare_out_dir(path, "--out")
    runs = path / RUNS_FILE
    try:
        if runs.exists():
            with runs.open("a"):
                pass
    except OSError as exc:
        raise InputError(f"--out {path}: cannot write there ({exc.strerror or exc})") from None
    return path


def read_records(path: Path) -> list[dict[str, Any]]:
    """Every complete record of a runs.jsonl (none if the file does not exist); the last one per id wins."""
    if not path.exists():
        return []
    by_id: dict[str, dict[str, Any]] = {}
    for record in _lines(path):
        by_id[str(record["id"])] = record
    return list(by_id.values())


def _lines(path: Path) -> Iterator[dict[str, Any]]:
    with path.open(encoding="utf-8", errors="replace") as fh:
        for number, line in enumerate(fh, start=1):
            if not line.endswith("\n"):
                return  # cut short by a kill: the run is not recorded and runs again
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                raise InputError(f"{path}:{number}: not a JSON record; fix or remove the line") from None
            if not isinstance(record, dict) or "id" not in record:
                raise InputError(f"{path}:{number}: a record needs an 'id'")
            yield record


class RunStore:
    """The append side of runs.jsonl; ``known`` holds every recorded id."""

    def __init__(self, out_dir: Path) -> None:
        self.path = Path(out_dir) / RUNS_FILE
        self.records = {str(r["id"]): r for r in read_records(self.path)}
        self._fh: IO[str] | None = None

    @property
    def known(self) -> set[str]:
        return set(self.records)

    def __enter__(self) -> RunStore:
        self._cut_partial_line()
        self._fh = self.path.open("a", encoding="utf-8")
        return self

    def __exit__(self, *exc: object) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def _cut_partial_line(self) -> None:
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):
            with self.path.open("r+b") as fh:
                fh.truncate(data.rfind(b"\n") + 1)

    def append(self, run_id: str, params: Mapping[str, Any], outcome: Mapping[str, Any]) -> dict[str, Any] | None:
        """Write one finished run (flushed to the OS at once); None if the id is recorded already."""
        if run_id in self.records:
            return None
        assert self._fh is not None, "RunStore.append outside 'with'"
        record = {"id": run_id, "params": dict(params), "status": outcome["status"],
                  "metrics": outcome.get("metrics"), "wall_s": outcome.get("wall_s"), "cpu_s": outcome.get("cpu_s"),
                  "error": outcome.get("error"),
                  "finished": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")}
        record = dict(to_jsonable(record))
        self._fh.write(json.dumps(record, allow_nan=False, separators=(",", ":")) + "\n")
        self._fh.flush()
        self.records[run_id] = record
        return record
