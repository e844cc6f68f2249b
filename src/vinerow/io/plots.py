"""Every figure vinerow draws (matplotlib, Agg backend; imported only when a plot is asked for).

One rule for all of them: each axis says what it shows, in which unit and, for
positions and distances, in which frame (``map`` is the simulator's fixed
frame, REP 105; ``odom`` the dead-reckoning frame starting at 0, 0, 0;
``base_link`` the robot); dashed reference lines carry a legend entry;
legends sit outside the axes so they never cover data; y ranges follow the
data, not a filter's start-up transient.

* :func:`figure_map`, :func:`figure_distance_angle`, :func:`figure_timeline`:
  ``vinerow sim`` (trajectory over the vineyard map, thesis Fig. 4.7, actions);
* :func:`figure_compare`: ``vinerow compare``;
* :func:`figure_odometry`: ``vinerow odom --plot``;
* :func:`figure_slip_curves`: ``vinerow terra --plot``;
* :func:`figure_replay`: ``vinerow replay`` (``fig_4_7.png``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon

from vinerow.errors import InputError
from vinerow.io.atomic import atomic_file

if TYPE_CHECKING:
    from vinerow.estimation.odometry import OdometryResult
    from vinerow.io.replay import ReplayFrame
    from vinerow.sim.loop import SimResult
    from vinerow.sim.world import World
    from vinerow.terramechanics.soils import Soil
    from vinerow.terramechanics.wheel import WheelModel

DECISION_COLORS = {
    "goStraight": "#4c72b0", "goCloser": "#dd8452", "goFurther": "#55a868", "rightRot": "#c44e52",
    "leftRot": "#8172b3", "track": "#64b5cd", "slow": "#ccb974", "stop": "#333333", "turn": "#da8bc3",
}
LEGEND_OUTSIDE: dict[str, Any] = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0,
                                  "fontsize": 8}


def legend_outside(ax: Any) -> None:
    """The legend to the right of the axes (never over the data); nothing when no artist has a label."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(handles, labels, **LEGEND_OUTSIDE)


def save(fig: Any, path: Path, dpi: int = 110) -> Path:
    """Write and close ``fig``, atomically (a full disk leaves no partial file); outside legends fit in the box.

    Raises ``InputError`` for a file name matplotlib cannot write (an unknown
    suffix) and ``OSError`` for a write error (the CLI's exit status 1).
    """
    target = Path(path)
    try:
        with atomic_file(target) as tmp:
            fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format=target.suffix.lstrip(".").lower() or None)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot write the plot ({exc.strerror or exc})", str(target)) from None
    except ValueError as exc:
        raise InputError(f"cannot write the plot {target}: {exc}") from None
    finally:
        plt.close(fig)
    return Path(path)


def data_range(*series: Any, margin: float = 0.08) -> tuple[float, float] | None:
    """The (low, high) of the finite values of every series, widened by ``margin`` of the span; None if empty."""
    finite = [np.asarray(s, dtype=np.float64) for s in series]
    values = np.concatenate([s[np.isfinite(s)] for s in finite]) if finite else np.empty(0)
    if values.size == 0:
        return None
    lo, hi = float(values.min()), float(values.max())
    pad = margin * (hi - lo) if hi > lo else max(abs(hi), 1.0) * margin
    return lo - pad, hi + pad


def settled(filtered: Any, reference: tuple[float, float] | None) -> Any:
    """``filtered`` from its first sample inside ``reference`` on: a filter's start-up transient left out."""
    f = np.asarray(filtered, dtype=np.float64)
    if reference is None or f.size == 0:
        return f[1:]
    inside = np.flatnonzero((f >= reference[0]) & (f <= reference[1]))
    return f[inside[0]:] if inside.size else f[1:]


def _fit_y(ax: Any, measured: Any, truth: Any, filtered: Any, unit: str) -> None:
    """The y range of measured, truth and the settled filter; a note when the filter's start is off scale."""
    ref = data_range(measured, truth, margin=0.0)
    rng = data_range(measured, truth, settled(filtered, ref))
    if rng is None:
        return
    ax.set_ylim(*rng)
    f = np.asarray(filtered, dtype=np.float64)
    off = np.isfinite(f) & ((f < rng[0]) | (f > rng[1]))
    if off.any():
        first = float(f[np.flatnonzero(off)[0]])
        ax.text(1.0, 1.01, f"filtered start-up off scale (from {first:.3g} {unit})", transform=ax.transAxes,
                ha="right", va="bottom", fontsize=7, color="#1f77b4")


# --- vinerow sim --------------------------------------------------------------------------------


def plot_map(world: World, ax: Any, results: Sequence[SimResult] = (), labels: Sequence[str] = ()) -> None:
    """The vineyard from above (map frame): canopy slabs (gaps left open), posts, the followed face, trajectories."""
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
            ax.add_patch(Polygon(poly, closed=True, facecolor="#6a994e", edgecolor="#386641", lw=0.5, alpha=0.8,
                                 label="canopy" if r == 0 and i == 0 else None))
            i = j
    posts = world.posts[world.posts[:, 2] >= world.spec.posts.radius_m - 1e-9]
    ax.plot(posts[:, 0], posts[:, 1], "s", color="#7f4f24", ms=3, label="posts")
    f = world.followed_face
    ax.plot(f.xy[:, 0], f.xy[:, 1], "-", color="#bc4749", lw=1.0, label=f"followed face {f.name}")
    collided = False
    for k, res in enumerate(results):
        label = labels[k] if k < len(labels) else "robot (ground truth)"
        ax.plot(res.x, res.y, "-", lw=1.2, label=label)
        if len(res.x):
            ax.plot(res.x[0], res.y[0], "o", color="k", ms=4, label="start" if k == 0 else None)
        for c in res.collisions:
            ax.plot(c["x_m"], c["y_m"], "x", color="red", ms=10, mew=2, label=None if collided else "collision")
            collided = True
    x0, x1, y0, y1 = world.bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x, map frame (m)")
    ax.set_ylabel("y, map frame (m)")
    legend_outside(ax)


def figure_map(result: SimResult, path: Path) -> Path:
    """The trajectory over the vineyard map and the ground-truth lateral error over time."""
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(10, 8), gridspec_kw={"height_ratios": [2, 1]})
    plot_map(result.world, ax, [result])
    ax.set_title(f"Trajectory over the vineyard ({result.metrics.get('scenario', 'world')})")
    ax2.plot(result.t, 100 * result.lateral_error_m, lw=0.8, label="lateral error (ground truth)")
    ax2.axhline(0.0, color="k", lw=0.6, ls="--", label=f"on the set line ({result.world.spec.follow.distance_m} m)")
    ax2.set_xlabel("simulated time t (s)")
    ax2.set_ylabel("lateral error to the face (cm)")
    ax2.grid(True, alpha=0.3)
    legend_outside(ax2)
    return save(fig, path)


def figure_distance_angle(result: SimResult, path: Path) -> Path:
    """Measured and filtered distance and angle over time (thesis Fig. 4.7 style), with ground truth."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    d_des = result.world.spec.follow.distance_m
    truth_d = d_des + result.lateral_error_m
    a1.plot(result.t, result.measured_distance_m, ".", ms=1.5, color="#999999", label="measured")
    a1.plot(result.t, result.filtered_distance_m, "-", lw=1.0, color="#1f77b4", label="filtered")
    a1.plot(result.t, truth_d, "-", lw=0.8, color="#d62728", label="ground truth")
    a1.axhline(d_des, color="k", lw=0.6, ls="--", label=f"set distance {d_des} m")
    a1.set_ylabel("distance to canopy,\nbase_link (m)")
    _fit_y(a1, result.measured_distance_m, np.append(truth_d, d_des), result.filtered_distance_m, "m")
    a1.grid(True, alpha=0.3)
    legend_outside(a1)
    a2.plot(result.t, result.measured_heading_deg, ".", ms=1.5, color="#999999", label="measured")
    a2.plot(result.t, result.filtered_heading_deg, "-", lw=1.0, color="#1f77b4", label="filtered")
    a2.plot(result.t, result.heading_error_deg, "-", lw=0.8, color="#d62728", label="ground truth")
    a2.set_ylabel("angle to canopy,\nbase_link (deg)")
    a2.set_xlabel("simulated time t (s)")
    _fit_y(a2, result.measured_heading_deg, result.heading_error_deg, result.filtered_heading_deg, "deg")
    a2.grid(True, alpha=0.3)
    legend_outside(a2)
    fig.suptitle("Distance and angle to the canopy: measured, filtered, true")
    return save(fig, path)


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


def figure_timeline(result: SimResult, path: Path) -> Path:
    """The controller's action and the steering mode over time, as coloured bars."""
    fig, ax = plt.subplots(figsize=(10, 2.6))
    seen: set[str] = set()
    for label, start, width in _spans(result.t, result.decision):
        ax.broken_barh([(start, width)], (1.1, 0.8), color=DECISION_COLORS.get(label, "#aaaaaa"),
                       label=None if label in seen else f"action {label}")
        seen.add(label)
    modes = sorted(set(result.mode))
    cmap = plt.get_cmap("tab10")
    for label, start, width in _spans(result.t, result.mode):
        ax.broken_barh([(start, width)], (0.1, 0.8), color=cmap(modes.index(label) % 10),
                       label=None if f"mode {label}" in seen else f"mode {label}")
        seen.add(f"mode {label}")
    ax.set_yticks([0.5, 1.5], labels=["steering mode", "action"])
    ax.set_xlabel("simulated time t (s)")
    ax.set_title("Action timeline")
    legend_outside(ax)
    return save(fig, path)


# --- vinerow compare ----------------------------------------------------------------------------


def _cm(by: dict[str, dict[str, Any]], scenarios: Sequence[str], key: str) -> list[float]:
    out = []
    for sc in scenarios:
        v = by.get(sc, {}).get(key)
        out.append(100 * float(v) if v is not None and math.isfinite(float(v)) else np.nan)
    return out


def figure_compare(rows: Sequence[dict[str, Any]], path: Path) -> Path:
    """Per scenario and controller/filter: lateral error RMS, p95, max; filtered and measured distance error."""
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    runs = list(dict.fromkeys(f"{r['controller']}/{r['filter']}" for r in rows))
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(max(8, 1.6 * len(scenarios) * max(1, len(runs)) / 2), 7))
    width = 0.8 / max(1, len(runs))
    x = np.arange(len(scenarios))
    for k, run in enumerate(runs):
        by = {r["scenario"]: r for r in rows if f"{r['controller']}/{r['filter']}" == run}
        pos = x - 0.4 + width * (k + 0.5)
        ax.bar(pos, _cm(by, scenarios, "lateral_error_rms_m"), width * 0.9, label=f"{run} RMS")
        ax.plot(pos, _cm(by, scenarios, "lateral_error_p95_m"), "v", color="k", ms=5, label="p95" if k == 0 else None)
        ax.plot(pos, _cm(by, scenarios, "lateral_error_max_m"), "_", color="r", ms=12, mew=2,
                label="max" if k == 0 else None)
        ax2.bar(pos, _cm(by, scenarios, "filtered_distance_error_rms_m"), width * 0.9, label=f"{run} filtered")
        ax2.plot(pos, _cm(by, scenarios, "measured_distance_error_rms_m"), "o", color="k", ms=4,
                 label="measured (one frame)" if k == 0 else None)
    for a in (ax, ax2):
        a.set_xticks(x, labels=scenarios)
        a.set_xlabel("scenario")
        a.grid(True, axis="y", alpha=0.3)
        legend_outside(a)
    ax.set_ylabel("lateral error to the face,\nground truth (cm)")
    ax.set_title("Lateral error to the canopy face (ground truth)")
    ax2.set_ylabel("distance error RMS,\nbase_link (cm)")
    ax2.set_title("Filtered and measured distance vs the true distance")
    fig.tight_layout()
    return save(fig, path)


# --- vinerow odom -------------------------------------------------------------------------------


def figure_odometry(result: OdometryResult, path: Path) -> Path:
    """The dead-reckoned path (odom frame, starting at 0, 0, 0) with its start and end."""
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(result.path[:, 0], result.path[:, 1], "-", lw=1.2, label="odometry")
    ax.plot(result.path[:1, 0], result.path[:1, 1], "go", label="start")
    ax.plot(result.path[-1:, 0], result.path[-1:, 1], "rs", label="end")
    ax.set_xlabel("x, odom frame (m)")
    ax.set_ylabel("y, odom frame (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    legend_outside(ax)
    ax.set_title(f"wheel odometry ({result.lines} lines, {result.skipped} skipped)")
    return save(fig, path, dpi=120)


# --- vinerow terra ------------------------------------------------------------------------------


def figure_slip_curves(path: Path, soil: Soil, radius_m: float, width_m: float, load_n: float, model: WheelModel,
                       slip: float | None = None) -> Path:
    """Drawbar pull, driving torque and sinkage of one wheel against slip from 0 to 0.6 into ``path``."""
    from vinerow.terramechanics.wheel import wheel_forces

    slips = np.linspace(0.0, 0.6, 61)
    f = wheel_forces(soil, radius_m, width_m, np.full(slips.shape, float(load_n)), slips, model=model)
    fig, axes = plt.subplots(3, 1, figsize=(7.4, 7.2), sharex=True)
    for ax, values, label in zip(
        axes,
        (f.drawbar_pull_n, f.torque_nm, f.sinkage_m * 1000.0),
        ("drawbar pull (N)", "driving torque (N m)", "sinkage (mm)"),
        strict=True,
    ):
        ax.plot(slips, values, lw=1.8, label=label.split(" (")[0])
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if slip is not None and 0.0 <= slip <= 0.6:
            ax.axvline(slip, color="0.5", ls="--", lw=1, label=f"requested slip {slip:g}")
    axes[0].axhline(0.0, color="k", lw=0.8, ls=":", label="zero pull (equilibrium)")
    for ax in axes:
        legend_outside(ax)
    axes[-1].set_xlabel("slip ratio s (1)")
    axes[0].set_title(f"{soil.name}: r = {radius_m} m, b = {width_m} m, W = {load_n} N")
    return save(fig, path)


# --- vinerow replay -----------------------------------------------------------------------------


def _replay_unmeasured_note(frames: Sequence[ReplayFrame]) -> str:
    """Why a replay has no measured wall: the planes rejected, by reason, and the frames without a plane."""
    rejected: dict[str, int] = {}
    for f in frames:
        key = getattr(f, "rejected", "")
        if key:
            rejected[key] = rejected.get(key, 0) + 1
    without = sum(1 for f in frames if getattr(f, "plane", None) is None and not getattr(f, "rejected", ""))
    n = sum(rejected.values())
    parts = [f"{n} planes rejected ({', '.join(f'{k} {v}' for k, v in rejected.items())})"] if rejected else []
    if without:
        parts.append(f"{without} frames without a plane")
    return "no measured wall in this bag" + (": " + ", ".join(parts) if parts else "")


def _shade_runs(ax: Any, t: Any, mask: Any, label: str) -> None:
    """Light bands over the runs of frames where ``mask`` holds (one legend entry)."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return
    step = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    starts = idx[np.r_[True, np.diff(idx) > 1]]
    ends = idx[np.r_[np.diff(idx) > 1, True]]
    for k, (a, b) in enumerate(zip(starts, ends, strict=True)):
        ax.axvspan(float(t[a]) - 0.5 * step, float(t[b]) + 0.5 * step, color="tab:red", alpha=0.12, lw=0,
                   label=label if k == 0 else None)


def figure_replay(frames: Sequence[ReplayFrame], bag_name: str, path: Path) -> Path:
    """Thesis Fig. 4.7 of a replayed bag: measured and filtered angle and distance, and the decisions.

    Measured points are the frames whose wall the filter used; walls found but rejected by the safety
    screen are crosses and every frame whose plane was rejected is shaded; the filtered line starts at
    the first measurement (before it, it is only the filter's initial state).  Without any measurement
    the axes say so, and why.
    """
    t0 = frames[0].stamp_s
    t = np.array([f.stamp_s - t0 for f in frames])
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True, gridspec_kw={"height_ratios": [3, 3, 1.4]})
    series = (
        ("heading_raw_deg", "heading_filtered_deg", "tab:red", "angle to the wall,\nbase_link (deg)", "deg"),
        ("distance_raw_m", "distance_filtered_m", "tab:blue", "distance to the wall,\nbase_link (m)", "m"),
    )
    used = np.array([bool(getattr(f, "measured", True)) for f in frames])
    rejected = np.array([bool(getattr(f, "rejected", "")) for f in frames])
    for ax, (raw_key, filt_key, color, ylabel, unit) in zip(axes[:2], series, strict=True):
        raw = np.array([getattr(f, raw_key) for f in frames], dtype=np.float64)
        measured = np.where(used & np.isfinite(raw), raw, np.nan)
        refused = np.where(rejected & np.isfinite(raw), raw, np.nan)
        filt = np.array([getattr(f, filt_key) for f in frames], dtype=np.float64)
        start = int(np.flatnonzero(np.isfinite(measured))[0]) if np.isfinite(measured).any() else len(frames)
        filt[:start] = np.nan  # before the first measurement the estimate is only the initial state
        if np.isfinite(measured).any():
            ax.plot(t, measured, ".", ms=3, color="tab:gray", label="measured")
            ax.plot(t, filt, "-", color=color, label="filtered")
        else:
            ax.text(0.5, 0.5, _replay_unmeasured_note(frames), transform=ax.transAxes, ha="center", va="center",
                    fontsize=9, color="#444444", wrap=True)
            ax.set_yticks([])
        if np.isfinite(refused).any():
            ax.plot(t, refused, "x", ms=4, color="tab:orange", label="rejected (not used)")
        _shade_runs(ax, t, rejected, "plane rejected")
        ax.set_ylabel(ylabel)
        _fit_y(ax, measured, np.where(np.isfinite(measured), measured, refused), filt, unit)
        ax.grid(alpha=0.3)
        legend_outside(ax)
    ax = axes[2]
    names = sorted({f.decision for f in frames})
    ax.plot(t, [names.index(f.decision) for f in frames], drawstyle="steps-post", color="k")
    ax.set_yticks(range(len(names)), names)
    ax.set_ylabel("controller decision")
    ax.set_xlabel(f"time from the first frame (s; first stamp {t0:.3f} s)")
    ax.set_xlim(float(t[0]), max(float(t[-1]), float(t[0]) + 1e-3))
    ax.grid(alpha=0.3)
    fig.suptitle(f"Measured and filtered angle and distance (thesis Fig. 4.7): {bag_name}")
    return save(fig, path)
