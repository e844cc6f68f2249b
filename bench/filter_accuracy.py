"""Thesis vs constant-velocity Kalman filter on walls measured in the simulator (accuracy, not speed).

Runs the default scenario once (tracking controller, raw walls, so neither filter steers the robot), then replays
the recorded wall measurements through both filters and prints the RMS error of distance and heading against the
simulator's ground truth, and the CV / thesis ratio.

    .venv/bin/python bench/filter_accuracy.py [--seed N] [--speed M_PER_S] [--controller tracking|thesis]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from vinerow.estimation.filters import ConstantVelocityKalman, ThesisKalman, ThesisKalmanConfig
from vinerow.records import WallMeasurement
from vinerow.sim.scenarios import run_scenario


def _wall(d: float, h: float, s: float) -> WallMeasurement:
    return WallMeasurement(s, d, d, -math.sin(math.radians(h)), h, np.zeros(3), np.zeros(3))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--speed", type=float, default=None)
    ap.add_argument("--controller", default="tracking")
    args = ap.parse_args()
    r = run_scenario("default", seed=args.seed, controller=args.controller, filter_name="none", speed_mps=args.speed)
    d_des = float(r.world.spec.follow.distance_m)
    t = np.asarray(r.t)
    md, mh = np.asarray(r.measured_distance_m), np.asarray(r.measured_heading_deg)
    td, th = d_des + np.asarray(r.lateral_error_m), np.asarray(r.heading_error_deg)
    rms: dict[str, tuple[float, float]] = {}
    filters = {"raw": None, "thesis": ThesisKalman(ThesisKalmanConfig(x0=(0.0, 0.0, 0.0, d_des))),
               "cv": ConstantVelocityKalman()}
    for name, kf in filters.items():
        ed, eh = [], []
        for s, d, h, a, b in zip(t, md, mh, td, th, strict=True):
            w = _wall(d, h, s) if math.isfinite(d) and math.isfinite(h) else None
            if kf is None:
                ed.append(d - a if w else math.nan)
                eh.append(h - b if w else math.nan)
            else:
                e = kf.update(w, s)
                ed.append(e.distance_m - a)
                eh.append(e.heading_deg - b)
        ea, eb = np.asarray(ed[30:]), np.asarray(eh[30:])
        ok = np.isfinite(ea) & np.isfinite(eb)
        rms[name] = (float(np.sqrt(np.mean(ea[ok] ** 2))), float(np.sqrt(np.mean(eb[ok] ** 2))))
    print(f"default scenario, seed {args.seed}, controller {args.controller}, {len(t)} frames")
    for name, (a, b) in rms.items():
        print(f"  {name:7s} distance RMS {100 * a:5.2f} cm   heading RMS {b:5.2f} deg")
    ratio_d, ratio_h = rms["cv"][0] / rms["thesis"][0], rms["cv"][1] / rms["thesis"][1]
    print(f"  ratio cv/thesis: distance {ratio_d:.3f}, heading {ratio_h:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
