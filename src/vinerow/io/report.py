"""Reports of simulated runs: CSV/JSON outputs, matplotlib figures (Agg) and a small HTML page.

``write_run(result, out_dir)`` writes ``trajectory.csv`` (ground truth in the
world frame: ``t,x,y,yaw,mode`` and more), ``world.json`` (the world with
each canopy face polyline and the followed face), ``metrics.json``, three
figures (trajectory over the vineyard map; measured and filtered distance
and angle over time, as thesis Fig. 4.7; action timeline) and
``report.html`` that shows them with the metrics table.

``write_compare(rows, out_dir)`` writes the one table (``compare.csv``,
``compare.json``) and the one plot (``compare.png``) of ``vinerow compare``.
"""

from __future__ import annotations

import csv
import html
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon

from vinerow.errors import InputError
from vinerow.io.jsonable import to_jsonable
from vinerow.sim.loop import SimResult
from vinerow.sim.world import World, world_to_json

TRAJECTORY_COLUMNS = (
    "t", "x", "y", "yaw", "mode", "decision", "lateral_error_m", "heading_error_deg", "measured_distance_m",
    "filtered_distance_m", "measured_heading_deg", "filtered_heading_deg",
)
DECISION_COLORS = {
    "goStraight": "#4c72b0", "goCloser": "#dd8452", "goFurther": "#55a868", "rightRot": "#c44e52",
    "leftRot": "#8172b3", "track": "#64b5cd", "slow": "#ccb974", "stop": "#333333", "turn": "#da8bc3",
}


def _prepare(out_dir: Path) -> Path:
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"output folder {out} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create output folder {out}: {exc.strerror}") from None
    return out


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


# --- figures ------------------------------------------------------------------------------------


def plot_map(world: World, ax: Any, results: Sequence[SimResult] = (), labels: Sequence[str] = ()) -> None:
    """The vineyard from above: canopy slabs (gaps left open), posts, the followed face, trajectories."""
    for r in range(len(world.spec.rows)):
        left, right = world.face(r, "left"), world.face(r, "right")
        present = left.present
        i = 0
        n = len(present)
        while i < n:
            if not present[i]:
                i += 1
                continue
            j = i
            while j < n and present[j]:
                j += 1
            poly = np.vstack([left.xy[i:j + 1], right.xy[i:j + 1][::-1]])
            ax.add_patch(Polygon(poly, closed=True, facecolor="#6a994e", edgecolor="#386641", lw=0.5, alpha=0.8))
            i = j
    posts = world.posts[world.posts[:, 2] >= world.spec.posts.radius_m - 1e-9]
    ax.plot(posts[:, 0], posts[:, 1], "s", color="#7f4f24", ms=3, label="posts")
    f = world.followed_face
    ax.plot(f.xy[:, 0], f.xy[:, 1], "-", color="#bc4749", lw=1.0, label=f"followed face {f.name}")
    for k, res in enumerate(results):
        label = labels[k] if k < len(labels) else "robot (ground truth)"
        ax.plot(res.x, res.y, "-", lw=1.2, label=label)
        if len(res.x):
            ax.plot(res.x[0], res.y[0], "o", color="k", ms=4)
        for c in res.collisions:
            ax.plot(c["x_m"], c["y_m"], "x", color="red", ms=10, mew=2, label=f"collision ({c['with']})")
    x0, x1, y0, y1 = world.bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right", fontsize=7)


def figure_map(result: SimResult, path: Path) -> None:
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(10, 8), gridspec_kw={"height_ratios": [2, 1]})
    plot_map(result.world, ax, [result])
    ax.set_title(f"Trajectory over the vineyard ({result.metrics.get('scenario', 'world')})")
    ax2.plot(result.t, 100 * result.lateral_error_m, lw=0.8, label="lateral error (ground truth)")
    ax2.axhline(0.0, color="k", lw=0.5)
    ax2.set_xlabel("t (s)")
    ax2.set_ylabel("cm")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_distance_angle(result: SimResult, path: Path) -> None:
    """Measured and filtered distance and angle over time (thesis Fig. 4.7 style), with ground truth."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    d_des = result.world.spec.follow.distance_m
    a1.plot(result.t, result.measured_distance_m, ".", ms=1.5, color="#999999", label="measured")
    a1.plot(result.t, result.filtered_distance_m, "-", lw=1.0, color="#1f77b4", label="filtered")
    a1.plot(result.t, d_des + result.lateral_error_m, "-", lw=0.8, color="#d62728", label="ground truth")
    a1.axhline(d_des, color="k", lw=0.5, ls="--")
    a1.set_ylabel("distance (m)")
    a1.legend(fontsize=7, loc="upper right")
    a2.plot(result.t, result.measured_heading_deg, ".", ms=1.5, color="#999999", label="measured")
    a2.plot(result.t, result.filtered_heading_deg, "-", lw=1.0, color="#1f77b4", label="filtered")
    a2.plot(result.t, result.heading_error_deg, "-", lw=0.8, color="#d62728", label="ground truth")
    a2.set_ylabel("angle (deg)")
    a2.set_xlabel("t (s)")
    a2.legend(fontsize=7, loc="upper right")
    fig.suptitle("Distance and angle to the canopy: measured, filtered, true")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _spans(t: np.ndarray, labels: Sequence[str]) -> list[tuple[str, float, float]]:
    out: list[tuple[str, float, float]] = []
    if len(t) == 0:
        return out
    start = 0
    for i in range(1, len(labels) + 1):
        if i == len(labels) or labels[i] != labels[start]:
            end = t[i] if i < len(t) else t[-1] + (t[-1] - t[-2] if len(t) > 1 else 0.0)
            out.append((labels[start], float(t[start]), float(end - t[start])))
            start = i
    return out


def figure_timeline(result: SimResult, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(10, 2.6))
    seen: set[str] = set()
    for label, start, width in _spans(result.t, result.decision):
        ax.broken_barh([(start, width)], (1.1, 0.8), color=DECISION_COLORS.get(label, "#aaaaaa"),
                       label=None if label in seen else label)
        seen.add(label)
    modes = sorted(set(result.mode))
    cmap = plt.get_cmap("tab10")
    for label, start, width in _spans(result.t, result.mode):
        ax.broken_barh([(start, width)], (0.1, 0.8), color=cmap(modes.index(label) % 10),
                       label=None if f"mode {label}" in seen else f"mode {label}")
        seen.add(f"mode {label}")
    ax.set_yticks([0.5, 1.5], labels=["mode", "action"])
    ax.set_xlabel("t (s)")
    ax.set_title("Action timeline")
    ax.legend(fontsize=7, ncol=6, loc="upper center", bbox_to_anchor=(0.5, -0.35))
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


# --- files --------------------------------------------------------------------------------------


def _metrics_html(metrics: dict[str, Any]) -> str:
    rows = []
    for k, v in metrics.items():
        if isinstance(v, float):
            text = "n/a" if not math.isfinite(v) else f"{v:.4g}"
        elif isinstance(v, (dict, list)):
            text = html.escape(json.dumps(to_jsonable(v)))
        else:
            text = html.escape(str(v))
        rows.append(f"<tr><th>{html.escape(k)}</th><td>{text}</td></tr>")
    return "<table>" + "".join(rows) + "</table>"


_CSS = ("body{font-family:sans-serif;max-width:1100px;margin:1em auto}table{border-collapse:collapse}"
        "th,td{border:1px solid #ccc;padding:2px 8px;text-align:left}img{max-width:100%}")


def write_run(result: SimResult, out_dir: Path) -> dict[str, Path]:
    """All outputs of one run into ``out_dir``; returns the paths by name."""
    out = _prepare(out_dir)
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
    paths["world"].write_text(json.dumps(to_jsonable(world_to_json(result.world)), indent=1))
    metrics = {**result.metrics, "collision_events": result.collisions}
    paths["metrics"].write_text(json.dumps(to_jsonable(metrics), indent=2, allow_nan=False))
    figure_map(result, paths["map"])
    figure_distance_angle(result, paths["distance_angle"])
    figure_timeline(result, paths["timeline"])
    title = f"vinerow sim: {result.metrics.get('scenario', '')} (seed {result.metrics.get('seed', '')})"
    body = [
        f"<h1>{html.escape(title)}</h1>",
        f"<p>Run ended: <b>{html.escape(result.end_reason)}</b>. Ground truth from the simulator; lateral error is "
        f"the distance of base_link to the followed canopy face minus {result.world.spec.follow.distance_m} m.</p>",
        _metrics_html(metrics),
        "<h2>Trajectory</h2><img src='trajectory.png'>",
        "<h2>Distance and angle (as thesis Fig. 4.7)</h2><img src='distance_angle.png'>",
        "<h2>Actions</h2><img src='timeline.png'>",
        "<p>Files: <a href='trajectory.csv'>trajectory.csv</a>, <a href='world.json'>world.json</a>, "
        "<a href='metrics.json'>metrics.json</a></p>",
    ]
    paths["report"].write_text(f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
                               f"</title><style>{_CSS}</style></head><body>{''.join(body)}</body></html>")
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
    out = _prepare(out_dir)
    paths = {"csv": out / "compare.csv", "json": out / "compare.json", "plot": out / "compare.png"}
    with paths["csv"].open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COMPARE_COLUMNS)
        for r in rows:
            w.writerow([_fmt(r.get(c, "")) for c in COMPARE_COLUMNS])
    paths["json"].write_text(json.dumps(to_jsonable(list(rows)), indent=1))
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    runs = list(dict.fromkeys(f"{r['controller']}/{r['filter']}" for r in rows))
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(max(10, 2.2 * len(scenarios) * max(1, len(runs)) / 2), 4))
    width = 0.8 / max(1, len(runs))
    x = np.arange(len(scenarios))

    def values(by: dict[str, dict[str, Any]], key: str) -> list[float]:
        out = []
        for sc in scenarios:
            v = by.get(sc, {}).get(key)
            out.append(100 * float(v) if v is not None and math.isfinite(float(v)) else np.nan)
        return out

    for k, run in enumerate(runs):
        by = {r["scenario"]: r for r in rows if f"{r['controller']}/{r['filter']}" == run}
        pos = x - 0.4 + width * (k + 0.5)
        ax.bar(pos, values(by, "lateral_error_rms_m"), width * 0.9, label=f"{run} RMS")
        ax.plot(pos, values(by, "lateral_error_p95_m"), "v", color="k", ms=5, label="p95" if k == 0 else None)
        ax.plot(pos, values(by, "lateral_error_max_m"), "_", color="r", ms=12, mew=2, label="max" if k == 0 else None)
        ax2.bar(pos, values(by, "filtered_distance_error_rms_m"), width * 0.9, label=f"{run} filtered")
        ax2.plot(pos, values(by, "measured_distance_error_rms_m"), "o", color="k", ms=4,
                 label="measured (one frame)" if k == 0 else None)
    ax.set_xticks(x, labels=scenarios)
    ax.set_ylabel("lateral error (cm)")
    ax.set_title("Lateral error to the canopy face (ground truth)")
    ax.legend(fontsize=7)
    ax2.set_xticks(x, labels=scenarios)
    ax2.set_ylabel("distance error RMS (cm)")
    ax2.set_title("Filtered and measured distance vs the true distance")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(paths["plot"], dpi=110)
    plt.close(fig)
    return paths
