"""Write a small ROS 1 bag of synthetic D435 wall frames for ``vinerow replay``.

    .venv/bin/python examples/make_bag.py wall.bag [--frames 30] [--rate 15]

Each frame is :func:`vinerow.sim.synthetic.synthetic_wall_frame` at quarter
resolution (160 x 120 points): a vine wall 0.6 m away whose yaw swings by a
few degrees, with leaves, gaps and dropped pixels.  The bag is written by
:func:`vinerow.io.bags.write_cloud_bag` on the thesis topic; ``.bag`` gives
ROS 1, ``.mcap`` a ROS 2 bag folder.  Deterministic (seed 0).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from vinerow.io.bags import write_cloud_bag
from vinerow.sim.synthetic import DepthIntrinsics, synthetic_wall_frame

# The D435 depth stream at 160 x 120 (640 x 480 scaled by 1/4: same field of view).
QUARTER = DepthIntrinsics(width=160, height=120, fx=96.25, fy=96.25, cx=79.5, cy=59.5)


def make_bag(path: Path, frames: int = 30, rate_hz: float = 15.0, seed: int = 0) -> Path:
    """The bag at ``path`` (refused if it exists) with ``frames`` clouds at ``rate_hz``."""
    rng = np.random.default_rng(seed)
    clouds = []
    for i in range(frames):
        yaw_deg = 4.0 * math.sin(2.0 * math.pi * i / max(frames, 1))
        frame = synthetic_wall_frame(rng, distance_m=0.6 + 0.02 * math.sin(i / 5.0), yaw_deg=yaw_deg,
                                     intrinsics=QUARTER)
        clouds.append((100.0 + i / rate_hz, frame.points))
    return write_cloud_bag(path, clouds)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="the bag to write (.bag: ROS 1; .mcap: ROS 2 folder)")
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--rate", type=float, default=15.0, help="frames per second")
    args = ap.parse_args()
    print(make_bag(args.out, args.frames, args.rate))


if __name__ == "__main__":
    main()
