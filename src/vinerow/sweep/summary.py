"""``DIR/summary.json`` and ``DIR/summary.html``: per-metric tables over seeds, the failures, and plots.

Runs with the same parameters except the seed form a *configuration*.  For
every numeric metric and configuration over its successful seeds:
``n``, ``median``, ``mean``, ``ci95`` (the 95 % confidence interval of the
mean, Student's t over the seeds; null with fewer than 2 seeds), ``min``,
``max`` and ``worst`` with ``worst_seed`` (the largest value, or the smallest
for metrics where more is better: :data:`HIGHER_IS_BETTER`).  Failed runs
are counted per configuration and grouped by error text at the top.  ``wall_s`` is
the time of the call that wrote the summary, ``runs_wall_s`` the sum of the
recorded runs' own wall times.
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from vinerow.io.jsonable import to_jsonable
from vinerow.sweep.spec import Run

HIGHER_IS_BETTER = frozenset({"coverage", "min_coverage", "row_sides_done", "distance_m", "realtime_factor"})
NOT_METRICS = frozenset({"seed"})
# plotted first (when present), then the other metrics up to PLOT_LIMIT
PLOT_FIRST = ("lateral_error_rms_m", "lateral_error_max_m", "heading_error_rms_deg", "collisions",
              "interventions", "min_coverage", "filtered_distance_error_rms_m", "wall_time_s")
PLOT_LIMIT = 8


def _numbers(metrics: Mapping[str, Any] | None) -> dict[str, float]:
    out: dict[str, float] = {}
    for k, v in (metrics or {}).items():
        if k in NOT_METRICS or isinstance(v, bool) or not isinstance(v, (int, float)):
            continue
        if math.isfinite(v):
            out[k] = float(v)
    return out


def _t975(dof: int) -> float:
    from scipy import stats

    return float(stats.t.ppf(0.975, dof))


def metric_stats(values: Sequence[tuple[int, float]], higher_is_better: bool) -> dict[str, Any]:
    """Median, mean, 95 % interval of the mean, extremes and the worst value with its seed, of ``(seed, value)``s."""
    xs = sorted(v for _, v in values)
    n = len(xs)
    mid = n // 2
    median = xs[mid] if n % 2 else 0.5 * (xs[mid - 1] + xs[mid])
    mean = sum(xs) / n
    ci: list[float] | None = None
    if n >= 2:
        sd = math.sqrt(sum((x - mean) ** 2 for x in xs) / (n - 1))
        half = _t975(n - 1) * sd / math.sqrt(n)
        ci = [mean - half, mean + half]
    seed, worst = (min if higher_is_better else max)(values, key=lambda sv: sv[1])
    return {"n": n, "median": median, "mean": mean, "ci95": ci, "min": xs[0], "max": xs[-1],
            "worst": worst, "worst_seed": seed}


def _config_key(params: Mapping[str, Any]) -> str:
    return json.dumps({k: v for k, v in params.items() if k != "seed"}, sort_keys=True, default=str)


def summarize(runs: Sequence[Run], records: Mapping[str, Mapping[str, Any]], wall_s: float | None = None
              ) -> dict[str, Any]:
    """The summary of a sweep's runs from their records (runs without a record are pending)."""
    groups: dict[str, list[Run]] = {}
    for run in runs:
        groups.setdefault(_config_key(run.params), []).append(run)
    varying = _varying([r.params for r in runs])
    done = [records[r.id] for r in runs if r.id in records]
    failed = [rec for rec in done if rec.get("status") != "ok"]
    metric_names: dict[str, None] = {}
    for rec in done:
        metric_names.update(dict.fromkeys(_numbers(rec.get("metrics"))))
    configurations = [_configuration(members, records, varying, list(metric_names)) for members in groups.values()]
    return dict(to_jsonable({
        "runs": len(runs), "done": len(done), "ok": len(done) - len(failed), "failed": len(failed),
        "pending": len(runs) - len(done), "wall_s": wall_s,
        "runs_wall_s": sum(float(rec.get("wall_s") or 0.0) for rec in done),
        "failures": _failures(failed), "varying": varying, "metrics": list(metric_names),
        "higher_is_better": sorted(HIGHER_IS_BETTER & set(metric_names)),
        "configurations": configurations,
    }))


def _varying(params: Sequence[Mapping[str, Any]]) -> list[str]:
    names: dict[str, None] = {}
    for p in params:
        names.update(dict.fromkeys(k for k in p if k != "seed"))
    return [k for k in names if len({json.dumps(p.get(k), default=str) for p in params}) > 1]


def _configuration(members: Sequence[Run], records: Mapping[str, Mapping[str, Any]], varying: Sequence[str],
                   metric_names: Sequence[str]) -> dict[str, Any]:
    params = {k: v for k, v in members[0].params.items() if k != "seed"}
    label = ", ".join(f"{k}={params.get(k)}" for k in varying) or "all runs"
    values: dict[str, list[tuple[int, float]]] = {m: [] for m in metric_names}
    failed = 0
    done = 0
    for run in members:
        rec = records.get(run.id)
        if rec is None:
            continue
        done += 1
        if rec.get("status") != "ok":
            failed += 1
            continue
        for k, v in _numbers(rec.get("metrics")).items():
            values[k].append((int(run.params["seed"]), v))
    stats = {m: metric_stats(v, m in HIGHER_IS_BETTER) for m, v in values.items() if v}
    return {"label": label, "params": params, "runs": len(members), "done": done, "failed": failed,
            "metrics": stats}


def _failures(failed: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    by_error: dict[str, list[str]] = {}
    for rec in failed:
        by_error.setdefault(str(rec.get("error") or "unknown error"), []).append(str(rec["id"]))
    return [{"error": e, "count": len(ids), "runs": ids}
            for e, ids in sorted(by_error.items(), key=lambda kv: -len(kv[1]))]


def write_summary(summary: Mapping[str, Any], out_dir: Path) -> tuple[Path, Path]:
    """Write summary.json, the plots and summary.html into ``out_dir``; the two paths."""
    out = Path(out_dir)
    plots = _plots(summary, out)
    data = dict(summary)
    data["plots"] = {m: p.name for m, p in plots.items()}
    json_path = out / "summary.json"
    json_path.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n")
    html_path = out / "summary.html"
    html_path.write_text(_html(data))
    return json_path, html_path


def _metric_order(summary: Mapping[str, Any]) -> list[str]:
    """The metrics with the lateral error and the other PLOT_FIRST ones first."""
    names = list(summary["metrics"])
    first = [m for m in PLOT_FIRST if m in names]
    return first + [m for m in names if m not in first]


def _plots(summary: Mapping[str, Any], out: Path) -> dict[str, Path]:
    """One figure per metric: each configuration's median, 95 % interval and worst case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    configs = summary["configurations"]
    paths: dict[str, Path] = {}
    for metric in _metric_order(summary)[:PLOT_LIMIT]:
        rows = [(c["label"], c["metrics"][metric]) for c in configs if metric in c["metrics"]]
        if not rows:
            continue
        fig, ax = plt.subplots(figsize=(7.0, 1.2 + 0.35 * len(rows)))
        for i, (_, s) in enumerate(rows):
            if s["ci95"] is not None:
                ax.plot(s["ci95"], [i, i], color="#4c72b0", lw=4, alpha=0.5, solid_capstyle="butt")
            ax.plot([s["min"], s["max"]], [i, i], color="#999999", lw=1)
            ax.plot(s["median"], i, "o", color="#4c72b0")
            ax.plot(s["worst"], i, "x", color="#c44e52")
        ax.set_yticks(range(len(rows)), [label for label, _ in rows], fontsize=8)
        ax.invert_yaxis()
        ax.set_xlabel(f"{metric}   (o median, bar 95 % interval of the mean, line range, x worst)", fontsize=8)
        ax.set_title(metric, fontsize=10)
        ax.grid(True, axis="x", alpha=0.3)
        fig.tight_layout()
        path = out / f"plot_{metric}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths[metric] = path
    return paths


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return html.escape(str(value))


def _metric_table(metric: str, configs: Sequence[Mapping[str, Any]]) -> str:
    head = "<tr><th>configuration</th><th>n</th><th>median</th><th>mean</th><th>95 % interval</th>" \
           "<th>worst (seed)</th><th>min</th><th>max</th></tr>"
    rows = []
    for c in configs:
        s = c["metrics"].get(metric)
        if s is None:
            continue
        ci = "-" if s["ci95"] is None else f"{_fmt(s['ci95'][0])} .. {_fmt(s['ci95'][1])}"
        rows.append(f"<tr><td>{html.escape(c['label'])}</td><td>{s['n']}</td><td>{_fmt(s['median'])}</td>"
                    f"<td>{_fmt(s['mean'])}</td><td>{ci}</td><td>{_fmt(s['worst'])} ({s['worst_seed']})</td>"
                    f"<td>{_fmt(s['min'])}</td><td>{_fmt(s['max'])}</td></tr>")
    return f"<table>{head}{''.join(rows)}</table>"


def _html(summary: Mapping[str, Any]) -> str:
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>vinerow sweep</title><style>"
             "body{font-family:sans-serif;margin:2em}table{border-collapse:collapse;margin:0.5em 0 1.5em}"
             "td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}td:first-child{text-align:left}"
             "</style></head><body><h1>vinerow sweep</h1>",
             f"<p>{summary['runs']} runs: {summary['ok']} ok, {summary['failed']} failed, "
             f"{summary['pending']} not run; this call took {_fmt(summary.get('wall_s'))} s, the runs' own wall "
             f"times add up to {_fmt(summary.get('runs_wall_s'))} s. "
             f"Parameters varied: {html.escape(', '.join(summary['varying']) or 'seed only')}.</p>"]
    if summary["failures"]:
        parts.append("<h2>Failures</h2><table><tr><th>error</th><th>runs</th></tr>")
        parts += [f"<tr><td>{html.escape(f['error'])}</td><td>{f['count']}</td></tr>" for f in summary["failures"]]
        parts.append("</table>")
    plots = summary.get("plots", {})
    for metric in _metric_order(summary):
        worst = "smallest" if metric in HIGHER_IS_BETTER else "largest"
        parts.append(f"<h2>{html.escape(metric)}</h2><p>worst = {worst} value over the seeds</p>")
        if metric in plots:
            parts.append(f"<img src='{html.escape(plots[metric])}' alt='{html.escape(metric)}'>")
        parts.append(_metric_table(metric, summary["configurations"]))
    parts.append("</body></html>\n")
    return "".join(parts)
