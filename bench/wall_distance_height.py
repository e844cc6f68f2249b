"""At which height should the wall distance be taken?  Error of the fitted wall's distance against the truth.

Runs the default scenario (tracking controller, CV filter) with a frame hook and, for every fitted wall, evaluates
the horizontal distance from base_link's vertical axis to the fitted plane at several heights, and the
perpendicular distance from base_link's origin, against the simulator's true distance to the face (set distance +
lateral error).  Also prints the fitted plane's tilt.  docs/perception.md ("Wall distance") quotes its output.

    .venv/bin/python bench/wall_distance_height.py [--seed 2]
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from vinerow.sim.scenarios import run_scenario

HEIGHTS_M = (0.0, 0.7, 1.0, 1.2, 1.5)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=2)
    args = ap.parse_args()
    rows: list[list[float]] = []

    def hook(t: float, cloud: np.ndarray, frame: Any) -> None:
        w = frame.wall
        if w is None:
            return
        n, p0 = np.asarray(w.normal_base), np.asarray(w.point_base)
        horizontal = math.hypot(float(n[0]), float(n[1]))
        row = [t, abs(float(n @ p0)), math.degrees(math.asin(min(1.0, abs(float(n[2])))))]
        row += [abs(float(n @ (np.array([0.0, 0.0, h]) - p0))) / horizontal for h in HEIGHTS_M]
        rows.append(row)

    r = run_scenario("default", seed=args.seed, controller="tracking", filter_name="cv", speed_mps=0.5,
                     frame_hook=hook)
    a = np.array(rows)
    true = float(r.world.spec.follow.distance_m) + np.interp(a[:, 0], r.t, r.lateral_error_m)
    keep = a[:, 0] > 2.0
    print(f"default scenario, seed {args.seed}: {int(keep.sum())} walls")
    print(f"fitted plane tilt: mean {a[keep, 2].mean():.2f} deg, std {a[keep, 2].std():.2f} deg")
    names = ["perpendicular from base_link's origin"] + [f"horizontal at {h:.1f} m" for h in HEIGHTS_M]
    for j, name in enumerate(names, start=1):
        col = 1 if j == 1 else j + 1
        e = a[keep, col] - true[keep]
        print(f"  {name:40s} error mean {100 * e.mean():+.2f} cm, std {100 * e.std():.2f} cm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
