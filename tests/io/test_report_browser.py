"""report.html in a real browser: Debian's chromium, headless, loads it with no console error and no failed request.

The page is served by a localhost ``http.server`` that records every request
and its status; chromium loads it twice: once with ``--dump-dom`` and
``--enable-logging=stderr`` (console messages appear there as ``CONSOLE``
lines), once for a ``--screenshot`` at 1280x2000.  Without chromium the test
skips, except in CI (``CI=true``), where chromium is part of the test install
(scripts/install.sh --test) and its absence is a failure.
"""

from __future__ import annotations

import functools
import os
import re
import shutil
import subprocess
import threading
from collections.abc import Iterator
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import pytest

from vinerow.io.report import write_run
from vinerow.sim.camera import CameraConfig
from vinerow.sim.scenarios import run_scenario
from vinerow.sim.world import World, block_spec

CHROMIUM_FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
)


def _chromium() -> str:
    path = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
    if path is None:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("chromium is missing in CI: scripts/install.sh --test installs Debian's chromium")
        pytest.skip("chromium is not installed (apt-get install chromium; scripts/install.sh --test does)")
    return path


class _Recorder(SimpleHTTPRequestHandler):
    requests: list[tuple[str, int]]

    def log_request(self, code: Any = "-", size: Any = "-") -> None:
        self.requests.append((self.path, int(code) if str(code).isdigit() else 0))

    def log_message(self, format: str, *args: Any) -> None:
        pass


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, Path, list[tuple[str, int]]]]:
    out = tmp_path_factory.mktemp("report")
    world = World.from_spec(block_spec(seed=2, rows=2, length_m=5.0))
    result = run_scenario("default", world=world, controller="tracking", filter_name="cv", max_time_s=4.0,
                          camera=CameraConfig(width_px=320, height_px=240))
    baseline = {**result.metrics, "controller": "thesis", "filter": "none", "lateral_error_rms_m": 0.04}
    write_run(result, out, baseline_metrics=baseline)
    requests: list[tuple[str, int]] = []
    handler = type("Handler", (_Recorder,), {"requests": requests})
    server = ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(handler, directory=str(out)))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/report.html", out, requests
    finally:
        server.shutdown()
        server.server_close()


def _run_chromium(args: list[str], profile: Path) -> subprocess.CompletedProcess[str]:
    cmd = [_chromium(), *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=180, check=False)


def test_report_loads_without_errors_and_screenshots(served: tuple[str, Path, list[tuple[str, int]]],
                                                     tmp_path: Path) -> None:
    url, out, requests = served
    html = (out / "report.html").read_text()
    assert not re.search(r"""(src|href)\s*=\s*['"]?(https?:)?//""", html), "the report must work offline"
    assert "name='viewport'" in html
    dom = _run_chromium(["--dump-dom", url], tmp_path / "profile1")
    assert dom.returncode == 0, dom.stderr[-2000:]
    assert "vinerow sim: scenario default, controller tracking, filter cv, seed 0" in dom.stdout
    console = [line for line in dom.stderr.splitlines() if ":CONSOLE" in line]
    assert console == [], console
    shot = tmp_path / "report.png"
    run = _run_chromium([f"--screenshot={shot}", "--window-size=1280,2000", url], tmp_path / "profile2")
    assert run.returncode == 0, run.stderr[-2000:]
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert shot.stat().st_size > 20_000  # a rendered page with figures, not a blank one
    failed = [(path, code) for path, code in requests if code >= 400]
    assert failed == [], failed
    fetched = {path.split("?")[0] for path, _ in requests}
    assert {"/report.html", "/trajectory.png", "/distance_angle.png", "/timeline.png"} <= fetched
    keep = os.environ.get("VINEROW_KEEP_SCREENSHOT")
    if keep:
        shutil.copy(shot, keep)
