"""Thesis vs constant-velocity Kalman filter on walls measured in the simulator (accuracy and lag, not speed).

For each scenario and seed: one closed-loop run with raw walls (``--filter none``, so neither filter steers the
robot), then the recorded walls replayed through the thesis filter (B.7), the CV filter without odometry and the
CV filter with the odometry pose as input (the recorded pose; the simulated wheel odometry drifts by less than
2 cm over a row on firm soil), each against the simulator's ground truth (distance and heading to the followed
face).  Prints a markdown table (RMS error after the first second, and the lag: the delay that minimises the RMS
of filtered(t) - true(t - lag)) and writes a plot.

    .venv/bin/python bench/filter_accuracy.py [--scenarios default noisy dropouts] [--seeds 1 2]
        [--controller tracking|thesis] [--plot docs/img/filters.png]
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from vinerow.estimation.filters import ConstantVelocityKalman, CVKalmanConfig, ThesisKalman, ThesisKalmanConfig
from vinerow.records import FloatArray, Pose2D, WallMeasurement
from vinerow.sim.metrics import best_lag_s
from vinerow.sim.scenarios import run_scenario

FILTERS = ("raw", "thesis", "cv", "cv+odometry")


def _wall(d: float, h: float, s: float) -> WallMeasurement:
    return WallMeasurement(s, d, d, -math.sin(math.radians(h)), h, np.zeros(3), np.zeros(3))


def _lag_s(t: FloatArray, est: FloatArray, true: FloatArray, max_lag_s: float = 1.5) -> float:
    return best_lag_s(t, est, true, np.isfinite(est), np.isfinite(true), max_lag_s, min_samples=30)


def replay(r, d_des: float, cv: CVKalmanConfig) -> dict[str, dict[str, FloatArray]]:
    t = np.asarray(r.t)
    md, mh = np.asarray(r.measured_distance_m), np.asarray(r.measured_heading_deg)
    out: dict[str, dict[str, FloatArray]] = {}
    makers = {
        "raw": None,
        "thesis": lambda: ThesisKalman(ThesisKalmanConfig(x0=(0.0, 0.0, 0.0, d_des))),
        "cv": lambda: ConstantVelocityKalman(replace(cv, use_odometry=False)),
        "cv+odometry": lambda: ConstantVelocityKalman(cv),
    }
    for name, make in makers.items():
        d_est, h_est = np.full(len(t), np.nan), np.full(len(t), np.nan)
        kf = make() if make is not None else None
        for i, s in enumerate(t):
            w = _wall(md[i], mh[i], s) if math.isfinite(md[i]) and math.isfinite(mh[i]) else None
            if kf is None:
                if w is not None:
                    d_est[i], h_est[i] = md[i], mh[i]
                continue
            pose = Pose2D(float(r.x[i]), float(r.y[i]), float(r.yaw[i]))
            e = kf.update(w, float(s), odom=pose)  # the thesis filter takes the pose and ignores it
            d_est[i], h_est[i] = e.distance_m, e.heading_deg
        out[name] = {"d": d_est, "h": h_est}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=["default", "noisy", "dropouts"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[1, 2])
    ap.add_argument("--speed", type=float, default=None)
    ap.add_argument("--controller", default="tracking")
    ap.add_argument("--plot", type=Path, default=None, help="write a PNG of the errors (e.g. docs/img/filters.png)")
    ap.add_argument("--cv", nargs="*", default=[], metavar="FIELD=VALUE", help="CVKalmanConfig overrides")
    args = ap.parse_args()
    cv = replace(CVKalmanConfig(), **{k: float(v) for k, v in (a.split("=", 1) for a in args.cv)})
    print("| scenario | seed | filter | distance RMS (cm) | distance lag (s) | heading RMS (deg) | heading lag (s) |")
    print("|---|---|---|---|---|---|---|")
    first = None
    summary: dict[str, list[tuple[float, float]]] = {f: [] for f in FILTERS}
    for sc in args.scenarios:
        for seed in args.seeds:
            r = run_scenario(sc, seed=seed, controller=args.controller, filter_name="none", speed_mps=args.speed)
            d_des = float(r.world.spec.follow.distance_m)
            t = np.asarray(r.t)
            td, th = d_des + np.asarray(r.lateral_error_m), np.asarray(r.heading_error_deg)
            inside = np.asarray(r.in_row, dtype=bool) & (t > t[0] + 1.0)
            td = np.where(inside, td, np.nan)
            th = np.where(inside, th, np.nan)
            res = replay(r, d_des, cv)
            if first is None:
                first = (sc, seed, t, td, th, res)
            for name in FILTERS:
                d, h = res[name]["d"], res[name]["h"]
                okd, okh = np.isfinite(d) & np.isfinite(td), np.isfinite(h) & np.isfinite(th)
                rd = float(np.sqrt(np.mean((d[okd] - td[okd]) ** 2)))
                rh = float(np.sqrt(np.mean((h[okh] - th[okh]) ** 2)))
                summary[name].append((rd, rh))
                print(f"| {sc} | {seed} | {name} | {100 * rd:.2f} | {_lag_s(t, d, td):.2f} | {rh:.2f} | "
                      f"{_lag_s(t, h, th):.2f} |", flush=True)
    print()
    for name in FILTERS:
        rd = np.mean([a for a, _ in summary[name]])
        rh = np.mean([b for _, b in summary[name]])
        print(f"mean over the runs: {name:12s} distance {100 * rd:.2f} cm, heading {rh:.2f} deg")
    base = summary["thesis"]
    for name in ("cv", "cv+odometry"):
        rd = np.mean([a / b[0] for (a, _), b in zip(summary[name], base, strict=True)])
        rh = np.mean([a / b[1] for (_, a), b in zip(summary[name], base, strict=True)])
        print(f"ratio {name}/thesis (mean of the runs): distance {rd:.3f}, heading {rh:.3f}")
    if args.plot is not None and first is not None:
        _plot(args.plot, *first)
        print(f"plot: {args.plot}")
    return 0


def _plot(path: Path, sc: str, seed: int, t: FloatArray, td: FloatArray, th: FloatArray,
          res: dict[str, dict[str, FloatArray]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    sel = (t > 10.0) & (t < 30.0)
    styles = {"raw": ("0.75", 0.8), "thesis": ("tab:orange", 1.2), "cv": ("tab:blue", 1.0),
              "cv+odometry": ("tab:green", 1.6)}
    for name, (color, lw) in styles.items():
        axes[0].plot(t[sel], 100 * (res[name]["d"] - td)[sel], color=color, lw=lw, label=name)
        axes[1].plot(t[sel], (res[name]["h"] - th)[sel], color=color, lw=lw, label=name)
    axes[0].set_ylabel("distance error (cm)")
    axes[1].set_ylabel("heading error (deg)")
    axes[1].set_xlabel("time (s)")
    axes[0].legend(ncol=4, fontsize=8)
    axes[0].set_title(f"filters against the simulator's truth: {sc}, seed {seed} (walls replayed)")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
