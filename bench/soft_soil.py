"""Soft-soil experiments of issue 6 (docs/soft-soil.md): prints the tables.

    .venv/bin/python bench/soft_soil.py            # everything, seeds 0 1 2
    .venv/bin/python bench/soft_soil.py --only wheels,estimation,params,torque   # no closed loop (fast)
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from soil_study import (
    DEFAULT_CASES,
    format_rows,
    patchy_soil,
    slip_estimation_run,
    soil_param_run,
    soil_table,
    summarize_table,
    torque_distribution_run,
)
from vinerow.records import DriveCommand, SteeringMode
from vinerow.sim.camera import CameraConfig
from vinerow.sim.robot import SimRobot, SimRobotConfig
from vinerow.sim.scenarios.soil import soft_block_spec
from vinerow.sim.world import block_spec
from vinerow.terramechanics.soils import get_soil
from vinerow.terramechanics.wheel import equilibrium_slip


def wheels() -> None:
    print("## 1. per-wheel slip on split soil (left wheels on clayey soil, right on firm), 2wd 0.3 m/s, 3 s")
    clay = get_soil("clayey soil")
    rows = []
    for model in ("kinematic", "force"):
        r = SimRobot(SimRobotConfig(soil_model=model))
        for _ in range(300):
            s = r.step(DriveCommand(SteeringMode.TWO_WD, 0.3), 0.01, lambda x, y: clay if y > 0 else None)
        rows.append({"model": model, "reported slip RL RR FR FL": np.round(s.wheel_slip, 3).tolist(),
                     "realised slip": np.round(s.realised_slip, 3).tolist(),
                     "max |reported - realised|": float(np.max(np.abs(s.wheel_slip - s.realised_slip))),
                     "yaw after 3 s (deg)": math.degrees(s.pose.yaw_rad), "x (m)": s.pose.x_m})
    print(format_rows(rows, list(rows[0])))
    print("\n## 1b. uniform soil: steady slip and sinkage (force model) against equilibrium_slip")
    rows = []
    for soil_name in ("sandy loam", "clayey soil", "dry sand"):
        soil = get_soil(soil_name)
        for rr, b in ((0.13, 0.08), (0.13, 0.20), (0.20, 0.20)):
            cfg = SimRobotConfig()
            cfg = SimRobotConfig(geometry=type(cfg.geometry)(wheel_radius_m=rr, wheel_width_m=b))
            r = SimRobot(cfg)
            for _ in range(600):
                s = r.step(DriveCommand(SteeringMode.TWO_WD, 0.3), 0.01, lambda x, y, soil=soil: soil)
            se, ze = equilibrium_slip(soil, rr, b, cfg.loads_n()[0])
            rows.append({"soil": soil_name, "r m": rr, "b m": b, "slip": float(s.wheel_slip[0]),
                         "equilibrium slip": se, "sinkage mm": 1e3 * float(s.sinkage_m[0]),
                         "equilibrium sinkage mm": 1e3 * ze,
                         "torque Nm": float(s.wheel_torque_nm[0]), "speed m/s": s.vx_mps})
    print(format_rows(rows, list(rows[0])))


def closed_loop(seeds: list[int], max_time_s: float) -> None:
    cam = CameraConfig(width_px=320, height_px=240)
    print(f"\n## 2. closed loop on the 'soft' scenario (30 m row, clayey soil, wet patches), seeds {seeds}, "
          f"camera 320x240, physics 50 Hz, max {max_time_s:.0f} s")
    t0 = time.perf_counter()
    firm = soil_table(lambda s: block_spec(seed=s, name="firm"), seeds, DEFAULT_CASES[:1], cam, max_time_s)
    for r in firm:
        r["case"] = "thesis robot on FIRM soil (reference)"
    rows = soil_table(lambda s: soft_block_spec(s), seeds, DEFAULT_CASES, cam, max_time_s)
    keys = ["case", "runs", "completed", "row_fraction", "lateral_error_rms_m", "lateral_error_max_m", "mean_slip",
            "max_sinkage_m", "stuck_s", "sim_time_s", "energy_per_m_j", "end_reasons"]
    print(format_rows(summarize_table(firm + rows), keys))
    print(f"({time.perf_counter() - t0:.0f} s wall)")


def estimation() -> None:
    print("\n## 3. online slip estimation (SlipEstimator) against the simulator's realised slip")
    print("sandy loam with wet clayey stripes under the left wheels every 3 m; drive profile of 36 s")
    rows = []
    for ref in ("gps", "vo"):
        for seed in (0, 1):
            m = slip_estimation_run(patchy_soil(get_soil("sandy loam"), get_soil("wet clayey soil")),
                                    reference=ref, seed=seed).metrics
            rows.append({"reference": ref, "seed": seed, **m})
    print(format_rows(rows, list(rows[0])))


def params() -> None:
    print("\n## 4. dominant soil parameters (n, phi) from noisy wheel torque, sinkage and slip")
    rows = []
    for name in ("sandy loam", "clayey soil", "dry sand", "LETE sand"):
        p = soil_param_run(get_soil(name))
        rows.append({"soil": name, "n true": p.n_true, "n est": p.n_est, "n err %": 100 * p.n_rel_error,
                     "phi true": p.phi_true_deg, "phi est": p.phi_est_deg, "phi err %": 100 * p.phi_rel_error,
                     "samples": p.samples, "slip range": f"{p.slip_range[0]:.2f}..{p.slip_range[1]:.2f}"})
    print(format_rows(rows, list(rows[0])))


def torque() -> None:
    print("\n## 5. torque-driven wheels: equal torques vs slip-aware distribution, 10 m at 0.3 m/s")
    rows = []
    combos = (("clayey soil", "sandy loam"), ("wet sandy loam", "sandy loam"), ("sandy loam", "dry sand"))
    for left, right in combos:
        soils = [get_soil(left), get_soil(right), get_soil(right), get_soil(left)]  # RL RR FR FL
        for tow in (10.0, 25.0):
            for st in ("equal", "slip_feedback", "min_power"):
                r = torque_distribution_run(st, soils, tow_n=tow)
                rows.append({"left / right soil": f"{left} / {right}", "tow N": tow, "strategy": st,
                             "mean slip": r.mean_slip, "max slip": r.max_slip, "energy J/m": r.energy_per_m_j,
                             "mean speed m/s": r.mean_speed_mps})
    print(format_rows(rows, list(rows[0])))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--max-time", type=float, default=450.0)
    ap.add_argument("--only", default="wheels,loop,estimation,params,torque")
    a = ap.parse_args()
    parts = a.only.split(",")
    seeds = [int(s) for s in a.seeds.split(",")]
    if "wheels" in parts:
        wheels()
    if "loop" in parts:
        closed_loop(seeds, a.max_time)
    if "estimation" in parts:
        estimation()
    if "params" in parts:
        params()
    if "torque" in parts:
        torque()


if __name__ == "__main__":
    main()
