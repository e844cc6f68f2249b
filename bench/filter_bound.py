"""How good can a causal filter of the wall distance be?  Noise structure and least-squares bounds (analysis).

For each scenario and seed: one closed-loop run with raw walls (``--filter none``, tracking controller), then

* the distance error's autocorrelation (measured - true, frames inside the row), at lags of 3 frames;
* how well the robot's own motion explains the true distance change per frame: the RMS residual of
  ``Δd - s·ds·sin(ψ)`` (the distance driven only) and of ``Δd - s·(f·sin ψ + l·cos ψ)`` (the move in the robot's
  frame, ``geometry.pose_delta``), with the true heading ψ;
* the RMS error of the best causal linear filter of the last ``L`` distance measurements (coefficients fitted by
  least squares *to the truth, on the same run*: an optimistic bound no real filter reaches), and of the same with
  the robot's lateral displacements over those frames as extra inputs (the row runs along x: its y differences);
* the thesis filter and vinerow's CV filter with odometry on the same walls.

    .venv/bin/python bench/filter_bound.py [--scenarios default noisy] [--seeds 1]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from filter_accuracy import replay  # bench/filter_accuracy.py, beside this script
from vinerow.estimation.filters import CVKalmanConfig
from vinerow.geometry import lateral_step, pose_delta
from vinerow.records import FloatArray, Pose2D
from vinerow.sim.scenarios import run_scenario


def _rms(a: FloatArray) -> float:
    return float(np.sqrt(np.mean(a**2)))


def _lstsq_rms(rows: list[FloatArray], target: FloatArray) -> float:
    x = np.array(rows)
    coef, *_ = np.linalg.lstsq(x, target, rcond=None)
    return _rms(x @ coef - target)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=["default", "noisy"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[1])
    ap.add_argument("--taps", nargs="+", type=int, default=[1, 3, 10, 30])
    args = ap.parse_args()
    for sc in args.scenarios:
        for seed in args.seeds:
            r = run_scenario(sc, seed=seed, controller="tracking", filter_name="none")
            d_des = float(r.world.spec.follow.distance_m)
            t, md = np.asarray(r.t), np.asarray(r.measured_distance_m)
            td, th = d_des + np.asarray(r.lateral_error_m), np.asarray(r.heading_error_deg)
            inside = np.asarray(r.in_row, dtype=bool)
            print(f"## {sc}, seed {seed}")
            ok = inside & np.isfinite(md) & (t > t[0] + 1.0)
            e = (md - td)[ok]
            e0 = e - e.mean()
            ac = [1.0] + [float(np.mean(e0[:-k] * e0[k:]) / np.var(e0)) for k in range(3, 31, 3)]
            print(f"distance error: mean {100 * e.mean():.3f} cm, std {100 * e.std():.3f} cm; true distance std "
                  f"{100 * np.std(td[ok]):.3f} cm")
            print("autocorrelation at lags 0, 3, ..., 30 frames:", " ".join(f"{a:.2f}" for a in ac))
            poses = [Pose2D(float(a), float(b), float(c)) for a, b, c in zip(r.x, r.y, r.yaw, strict=True)]
            step_ok = inside[1:] & inside[:-1]
            dd = np.diff(td)
            only_ds, full = np.zeros(len(dd)), np.zeros(len(dd))
            for k in range(len(dd)):
                f, left, dyaw = pose_delta(poses[k], poses[k + 1])
                psi = math.radians(th[k]) + 0.5 * dyaw
                only_ds[k] = math.hypot(f, left) * math.sin(psi)
                full[k] = lateral_step(f, left, psi)
            print(f"true distance change per frame: RMS {1e3 * _rms(dd[step_ok]):.4f} mm; residual of ds·sin(psi) "
                  f"{1e3 * _rms((dd - only_ds)[step_ok]):.4f} mm, of f·sin(psi) + l·cos(psi) "
                  f"{1e3 * _rms((dd - full)[step_ok]):.4f} mm")
            y = np.asarray(r.y)
            good = inside & (t > t[0] + 2.0)
            for taps in args.taps:
                idx = [i for i in range(taps, len(t)) if good[i] and np.all(np.isfinite(md[i - taps + 1:i + 1]))]
                plain = [np.r_[md[i - taps + 1:i + 1], 1.0] for i in idx]
                odo = [np.r_[md[i - taps + 1:i + 1], y[i] - y[i - taps + 1:i + 1], 1.0] for i in idx]
                print(f"best causal linear filter, {taps:2d} taps: {100 * _lstsq_rms(plain, td[idx]):.3f} cm; "
                      f"with the odometry's lateral motion: {100 * _lstsq_rms(odo, td[idx]):.3f} cm")
            res = replay(r, d_des, CVKalmanConfig())
            sel = inside & (t > t[0] + 1.0)
            for name in ("raw", "thesis", "cv+odometry"):
                d = res[name]["d"]
                m = sel & np.isfinite(d)
                print(f"{name:12s} distance RMS {100 * _rms(d[m] - td[m]):.3f} cm")
            print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
