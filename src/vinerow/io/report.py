"""Reports of simulated runs: CSV/JSON outputs and the HTML page; the figures are :mod:`vinerow.io.plots`.

``write_run(result, out_dir, baseline_metrics=None)`` writes
``trajectory.csv`` (ground truth in the map frame: ``t,x,y,yaw,mode`` and
more), ``world.json`` (the world with each canopy face polyline, the followed
face and ``frame_id`` ``"map"``), ``metrics.json``, three figures
(trajectory over the vineyard map; measured and filtered distance and angle
over time, as thesis Fig. 4.7; action timeline) and ``report.html``: a title
naming scenario, controller, filter and seed, the metrics against their
targets (:data:`SINGLE_SIDE_TARGETS` or :data:`BLOCK_TARGETS`, and against a
thesis baseline run when given), the figures and every metric with a human
name and its unit.  The page needs nothing but the files beside it (no
script, no external URL).

``write_compare(rows, out_dir)`` writes the one table (``compare.csv``,
``compare.json``) and the one plot (``compare.png``) of ``vinerow compare``.
"""

from __future__ import annotations

import csv
import html
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vinerow.config import MAP_FRAME
from vinerow.io.atomic import prepare_out_dir
from vinerow.io.jsonable import to_jsonable
from vinerow.io.plots import (
    DECISION_COLORS,
    figure_compare,
    figure_distance_angle,
    figure_map,
    figure_timeline,
    plot_map,
)
from vinerow.sim.loop import SimResult
from vinerow.sim.world import world_to_json

__all__ = [
    "BLOCK_TARGETS", "COMPARE_COLUMNS", "DECISION_COLORS", "MAP_FRAME", "SINGLE_SIDE_TARGETS", "TRAJECTORY_COLUMNS",
    "Target", "compare_table", "metric_name", "metrics_html", "plot_map", "read_trajectory_csv", "report_html",
    "summary_html", "targets_for", "write_compare", "write_run", "write_trajectory_csv",
]

TRAJECTORY_COLUMNS = (
    "t", "x", "y", "yaw", "mode", "decision", "lateral_error_m", "heading_error_deg", "measured_distance_m",
    "filtered_distance_m", "measured_heading_deg", "filtered_heading_deg",
)


def write_trajectory_csv(result: SimResult, path: Path) -> None:
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(TRAJECTORY_COLUMNS)
        for row in result.trajectory_rows():
            writer.writerow([_fmt(row[c]) for c in TRAJECTORY_COLUMNS])


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return "" if not math.isfinite(value) else f"{value:.6g}"
    return str(value)


def read_trajectory_csv(path: Path) -> dict[str, list[str]]:
    """Columns of a trajectory.csv as lists of strings (for tests and tools)."""
    with Path(path).open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: [r[k] for r in rows] for k in (rows[0].keys() if rows else TRAJECTORY_COLUMNS)}


# --- metrics for people --------------------------------------------------------------------------

# key -> (human name, unit shown, factor from the stored SI value to the unit shown)
METRIC_NAMES: dict[str, tuple[str, str, float]] = {
    "sim_time_s": ("simulated time", "s", 1.0),
    "wall_time_s": ("wall-clock time", "s", 1.0),
    "realtime_factor": ("real-time factor (simulated / wall-clock)", "", 1.0),
    "lateral_error_rms_m": ("lateral error RMS (ground truth)", "cm", 100.0),
    "lateral_error_p95_m": ("lateral error, 95th percentile", "cm", 100.0),
    "lateral_error_max_m": ("lateral error, largest", "cm", 100.0),
    "heading_error_rms_deg": ("heading error RMS (ground truth)", "deg", 1.0),
    "mode_changes": ("steering mode changes", "", 1.0),
    "collisions": ("collisions", "", 1.0),
    "distance_m": ("distance driven", "m", 1.0),
    "measured_distance_error_rms_m": ("measured distance error RMS (one frame)", "cm", 100.0),
    "filtered_distance_error_rms_m": ("filtered distance error RMS", "cm", 100.0),
    "filtered_heading_error_rms_deg": ("filtered angle error RMS", "deg", 1.0),
    "filter_lag_s": ("filter lag (best delay against the truth)", "s", 1.0),
    "frames": ("camera frames", "", 1.0),
    "frames_without_plane": ("frames without a wall plane", "", 1.0),
    "end_reason": ("end of the run", "", 1.0),
    "time_per_action_s": ("time per controller action", "s", 1.0),
    "time_per_mode_s": ("time per steering mode", "s", 1.0),
    "followed_face": ("followed canopy face", "", 1.0),
    "odometry": ("odometry the robot used", "", 1.0),
    "odometry_max_error_m": ("odometry drift, largest", "m", 1.0),
    "scenario": ("scenario", "", 1.0),
    "seed": ("seed", "", 1.0),
    "controller": ("controller", "", 1.0),
    "filter": ("filter", "", 1.0),
    "collision_events": ("collision events", "", 1.0),
    "row_sides": ("row sides", "", 1.0),
    "row_sides_done": ("row sides driven", "", 1.0),
    "mission_complete": ("mission complete", "", 1.0),
    "false_row_ends": ("false row ends (declared > 1 m early)", "", 1.0),
    "min_coverage": ("coverage of the worst row side", "%", 100.0),
    "coverage": ("coverage", "%", 100.0),
    "row_ends_found": ("row ends found", "", 1.0),
    "row_ends_located": ("row ends located within 0.25 m", "", 1.0),
    "max_row_end_error_m": ("row end error, largest", "m", 1.0),
    "row_end_error_m": ("row end error", "m", 1.0),
    "max_entry_lateral_error_m": ("entry lateral error, largest (first metre of a side)", "cm", 100.0),
    "entry_lateral_error_m": ("entry lateral error", "cm", 100.0),
    "time_s": ("time", "s", 1.0),
    "stops": ("stops", "", 1.0),
    "interventions": ("interventions (collisions + false row ends + stops)", "", 1.0),
    "interventions_by_kind": ("interventions by kind", "", 1.0),
}
_UNIT_SUFFIXES = (("_mps", "m/s"), ("_radps", "rad/s"), ("_degps", "deg/s"), ("_deg", "deg"), ("_rad", "rad"),
                  ("_hz", "Hz"), ("_ms", "ms"), ("_m", "m"), ("_s", "s"), ("_n", "N"), ("_nm", "N m"))


def metric_name(key: str) -> tuple[str, str, float]:
    """(human name, unit, factor) of a metric key; unknown keys are read from their unit suffix."""
    if key in METRIC_NAMES:
        return METRIC_NAMES[key]
    for suffix, unit in _UNIT_SUFFIXES:
        if key.endswith(suffix):
            return key[: -len(suffix)].replace("_", " "), unit, 1.0
    return key.replace("_", " "), "", 1.0


def format_value(value: Any, factor: float = 1.0) -> str:
    """One metric value as text: floats to 4 significant digits, NaN and None as n/a, booleans yes/no."""
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)) and factor == 1.0:
        return str(int(value))
    if isinstance(value, (float, int, np.floating, np.integer)):
        v = float(value) * factor
        return "n/a" if not math.isfinite(v) else f"{v:.4g}"
    return str(value)


@dataclass(frozen=True)
class Target:
    """A pass/fail target on one metric: ``metric op limit`` with ``limit`` in the metric's stored unit."""

    key: str
    op: str  # "<=" or ">="
    limit: float
    source: str

    def passes(self, value: Any) -> bool | None:
        """True/False against the limit; None when there is no finite value."""
        if value is None or isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
            return None
        v = float(value)
        if not math.isfinite(v):
            return None
        return v <= self.limit if self.op == "<=" else v >= self.limit


_SIDE_SOURCE = "issue 5, targets in the simulator, tracking controller at 0.5 m/s (bench/tracking.py)"
_BLOCK_SOURCE = "issue 5, block mission targets (bench/missions.py, docs/control.md)"
SINGLE_SIDE_TARGETS = (
    Target("lateral_error_rms_m", "<=", 0.02, _SIDE_SOURCE),
    Target("lateral_error_max_m", "<=", 0.06, _SIDE_SOURCE),
    Target("heading_error_rms_deg", "<=", 1.0, _SIDE_SOURCE),
    Target("collisions", "<=", 0, _SIDE_SOURCE),
)
BLOCK_TARGETS = (
    Target("min_coverage", ">=", 0.95, _BLOCK_SOURCE),
    Target("max_row_end_error_m", "<=", 0.25, _BLOCK_SOURCE),
    Target("max_entry_lateral_error_m", "<=", 0.10, _BLOCK_SOURCE),
    Target("false_row_ends", "<=", 0, _BLOCK_SOURCE),
    Target("collisions", "<=", 0, _BLOCK_SOURCE),
)


def targets_for(metrics: Mapping[str, Any]) -> tuple[Target, ...]:
    """The block targets for a whole-block mission (its metrics have ``min_coverage``), else one row side's."""
    return BLOCK_TARGETS if "min_coverage" in metrics else SINGLE_SIDE_TARGETS


def _baseline_text(target: Target, value: Any, base: Any, factor: float) -> str:
    text = format_value(base, factor)
    try:
        v, b = float(value), float(base)
    except (TypeError, ValueError):
        return html.escape(text)
    if math.isfinite(v) and math.isfinite(b) and b != 0.0 and target.key.endswith(("_m", "_deg")):
        better = v <= b if target.op == "<=" else v >= b
        text += f" ({v / b:.2f}x, {'better' if better else 'worse'})"
    return html.escape(text)


def summary_html(metrics: Mapping[str, Any], baseline_metrics: Mapping[str, Any] | None = None) -> str:
    """The targets table: each target's value, limit, PASS/FAIL, source; and the baseline's value if given."""
    targets = targets_for(metrics)
    head = "<tr><th>metric</th><th>value</th><th>target</th><th>unit</th><th>result</th>"
    head += "<th>thesis baseline</th>" if baseline_metrics is not None else ""
    rows = [head + "<th>target from</th></tr>"]
    verdicts = []
    for t in targets:
        name, unit, factor = metric_name(t.key)
        value = metrics.get(t.key)
        ok = t.passes(value)
        verdicts.append(ok)
        result = {True: "<td class='pass'>PASS</td>", False: "<td class='fail'>FAIL</td>",
                  None: "<td class='na'>no value</td>"}[ok]
        cells = (f"<tr><th>{html.escape(name)}</th><td>{format_value(value, factor)}</td>"
                 f"<td>{html.escape(t.op)} {format_value(t.limit, factor)}</td><td>{html.escape(unit)}</td>{result}")
        if baseline_metrics is not None:
            cells += f"<td>{_baseline_text(t, value, baseline_metrics.get(t.key), factor)}</td>"
        rows.append(cells + f"<td>{html.escape(t.source)}</td></tr>")
    passed = sum(1 for v in verdicts if v)
    kind = "block mission" if targets is BLOCK_TARGETS else "single row side"
    verdict = "all targets met" if passed == len(verdicts) else f"{passed} of {len(verdicts)} targets met"
    lines = [f"<p class='verdict'>Targets for a {kind}: <b>{verdict}</b>.</p>"]
    if baseline_metrics is not None:
        who = ", ".join(f"{k} {baseline_metrics.get(k)}" for k in ("scenario", "controller", "filter", "seed")
                        if k in baseline_metrics)
        lines.append(f"<p>Baseline: the thesis chain ({html.escape(who)}); ratio = this run / baseline.</p>")
    return "".join(lines) + "<table class='summary'>" + "".join(rows) + "</table>"


def _records_table(records: Sequence[Mapping[str, Any]]) -> str:
    """A small table of a list of dicts (row sides, stops, collision events) with human column names."""
    if not records:
        return "none"
    keys = list(dict.fromkeys(k for r in records for k in r))
    names = [metric_name(k) for k in keys]
    head = "".join(f"<th>{html.escape(n)}{f' ({html.escape(u)})' if u else ''}</th>" for n, u, _ in names)
    factors = [f for _, _, f in names]
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(_cell(r.get(k), f))}</td>" for k, f in zip(keys, factors, strict=True))
        + "</tr>" for r in records)
    return f"<table class='inner'><tr>{head}</tr>{body}</table>"


def _cell(value: Any, factor: float) -> str:
    if isinstance(value, Mapping):
        return ", ".join(f"{k} {format_value(v)}" for k, v in value.items())
    return format_value(value, factor)


def _value_html(value: Any, unit: str, factor: float) -> str:
    if isinstance(value, Mapping):
        if not value:
            return "none"
        sep = f" {unit}, " if unit else ", "
        return html.escape(sep.join(f"{k} {format_value(v, factor)}" for k, v in value.items()) + (f" {unit}"
                                                                                                    if unit else ""))
    if isinstance(value, (list, tuple)):
        if value and all(isinstance(v, Mapping) for v in value):
            return _records_table(value)
        return html.escape(", ".join(format_value(v, factor) for v in value)) or "none"
    return html.escape(format_value(value, factor))


def metrics_html(metrics: Mapping[str, Any]) -> str:
    """Every metric as a row: human name, value, unit; nested dicts as one line, lists of dicts as tables."""
    rows = ["<tr><th>metric</th><th>value</th><th>unit</th></tr>"]
    for key, value in metrics.items():
        name, unit, factor = metric_name(key)
        shown_unit = "" if isinstance(value, Mapping) else unit
        rows.append(f"<tr><th title='{html.escape(key)}'>{html.escape(name)}</th>"
                    f"<td>{_value_html(value, unit, factor)}</td><td>{html.escape(shown_unit)}</td></tr>")
    return "<table class='metrics'>" + "".join(rows) + "</table>"


_CSS = ("body{font-family:sans-serif;max-width:1100px;margin:1em auto;padding:0 1em;line-height:1.35}"
        "table{border-collapse:collapse;margin:.5em 0}th,td{border:1px solid #ccc;padding:2px 8px;text-align:left;"
        "vertical-align:top}th{font-weight:normal;background:#f4f4f4}table.inner th,table.inner td{font-size:90%}"
        "td.pass{color:#1a7f37;font-weight:bold}td.fail{color:#b42318;font-weight:bold}td.na{color:#777}"
        "img{max-width:100%;height:auto}.verdict{font-size:110%}@media(max-width:700px){body{margin:.5em}}")


def run_title(metrics: Mapping[str, Any]) -> str:
    """``vinerow sim: scenario S, controller C, filter F, seed N``."""
    parts = [f"{k} {metrics[k]}" for k in ("scenario", "controller", "filter", "seed") if k in metrics]
    return "vinerow sim: " + ", ".join(parts)


def report_html(result: SimResult, metrics: Mapping[str, Any], baseline_metrics: Mapping[str, Any] | None = None,
                files: Sequence[str] = ()) -> str:
    """The whole ``report.html`` page: self-contained except the figures, which are relative PNG paths."""
    title = run_title(metrics)
    d = result.world.spec.follow.distance_m
    body = [
        f"<h1>{html.escape(title)}</h1>",
        f"<p>Run ended: <b>{html.escape(result.end_reason)}</b>. Ground truth from the simulator (map frame); the "
        f"lateral error is the distance of base_link's origin to the followed canopy face minus {d} m.</p>",
        "<h2>Summary against the targets</h2>", summary_html(metrics, baseline_metrics),
        "<h2>Trajectory</h2><img src='trajectory.png' alt='trajectory over the vineyard map and lateral error'>",
        "<h2>Distance and angle (as thesis Fig. 4.7)</h2>"
        "<img src='distance_angle.png' alt='measured, filtered and true distance and angle'>",
        "<h2>Actions</h2><img src='timeline.png' alt='controller actions and steering modes over time'>",
        "<h2>All metrics</h2>", metrics_html(metrics),
        "<p>Files: " + ", ".join(f"<a href='{html.escape(f)}'>{html.escape(f)}</a>" for f in files) + "</p>",
    ]
    return ("<!doctype html><html lang='en'><head><meta charset='utf-8'>"
            "<meta name='viewport' content='width=device-width, initial-scale=1'><link rel='icon' href='data:,'>"
            f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>{''.join(body)}</body></html>")


# --- files --------------------------------------------------------------------------------------


def write_run(result: SimResult, out_dir: Path, baseline_metrics: Mapping[str, Any] | None = None) -> dict[str, Path]:
    """All outputs of one run into ``out_dir``; returns the paths by name.

    ``baseline_metrics`` (the metrics dict of a thesis-chain run, as ``vinerow
    sim --baseline`` passes it) adds a baseline column to the report's summary.
    """
    out = prepare_out_dir(out_dir)
    paths = {
        "trajectory": out / "trajectory.csv",
        "world": out / "world.json",
        "metrics": out / "metrics.json",
        "map": out / "trajectory.png",
        "distance_angle": out / "distance_angle.png",
        "timeline": out / "timeline.png",
        "report": out / "report.html",
    }
    write_trajectory_csv(result, paths["trajectory"])
    world = {**to_jsonable(world_to_json(result.world)), "frame_id": MAP_FRAME}
    paths["world"].write_text(json.dumps(world, indent=1))
    metrics = {**result.metrics, "collision_events": result.collisions}
    paths["metrics"].write_text(json.dumps(to_jsonable(metrics), indent=2, allow_nan=False))
    figure_map(result, paths["map"])
    figure_distance_angle(result, paths["distance_angle"])
    figure_timeline(result, paths["timeline"])
    files = [p.name for k, p in paths.items() if k in ("trajectory", "world", "metrics")]
    paths["report"].write_text(report_html(result, metrics, baseline_metrics, files), encoding="utf-8")
    return paths

COMPARE_COLUMNS = ("scenario", "controller", "filter", "lateral_error_rms_m", "lateral_error_p95_m",
                   "lateral_error_max_m", "heading_error_rms_deg", "mode_changes", "collisions", "end_reason",
                   "sim_time_s", "measured_distance_error_rms_m", "filtered_distance_error_rms_m", "filter_lag_s")


def compare_table(rows: Sequence[dict[str, Any]]) -> str:
    """The one text table of ``vinerow compare`` (errors in cm)."""
    head = f"{'scenario':<10} {'controller':<10} {'filter':<7} {'RMS cm':>7} {'p95 cm':>7} {'max cm':>7} " \
           f"{'head deg':>8} {'modes':>5} {'coll':>4} {'meas cm':>7} {'filt cm':>7} {'lag s':>5}  end"
    lines = [head, "-" * len(head)]
    for r in rows:
        def cm(key: str, r: dict[str, Any] = r) -> str:
            v = r.get(key)
            return "n/a" if v is None or not math.isfinite(float(v)) else f"{100 * float(v):.2f}"
        hd = r.get("heading_error_rms_deg")
        hd_text = "n/a" if hd is None or not math.isfinite(float(hd)) else f"{float(hd):.2f}"
        lag = r.get("filter_lag_s")
        lag_text = "n/a" if lag is None or not math.isfinite(float(lag)) else f"{float(lag):.2f}"
        lines.append(f"{r['scenario']:<10} {r['controller']:<10} {r['filter']:<7} {cm('lateral_error_rms_m'):>7} "
                     f"{cm('lateral_error_p95_m'):>7} {cm('lateral_error_max_m'):>7} {hd_text:>8} "
                     f"{r.get('mode_changes', 0):>5} {r.get('collisions', 0):>4} "
                     f"{cm('measured_distance_error_rms_m'):>7} {cm('filtered_distance_error_rms_m'):>7} "
                     f"{lag_text:>5}  {r.get('end_reason', '')}")
    return "\n".join(lines)


def write_compare(rows: Sequence[dict[str, Any]], out_dir: Path) -> dict[str, Path]:
    out = prepare_out_dir(out_dir)
    paths = {"csv": out / "compare.csv", "json": out / "compare.json", "plot": out / "compare.png"}
    with paths["csv"].open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COMPARE_COLUMNS)
        for r in rows:
            w.writerow([_fmt(r.get(c, "")) for c in COMPARE_COLUMNS])
    paths["json"].write_text(json.dumps(to_jsonable(list(rows)), indent=1))
    figure_compare(rows, paths["plot"])
    return paths
