"""Benchmark: four wheels at one slip, sinkage solve included, through the public API.

    taskset -c 0 .venv/bin/python bench/terra.py [--repeats N]

Targets (issue 6): median <= 10 us warm-started from the previous step (as a
simulator does: the previous sinkage passed as ``sinkage_guess_m`` while the
slip and loads drift), <= 15 us cold, and >= 5000x faster than the
straightforward scipy quad + brentq implementation measured in the same run.

The fast path is timed in short batches (20 calls, about 0.1 ms) and the
median over 1001 batches is reported, so that time slices given to other
processes on the shared cores fall into a minority of batches.  One
reference evaluation takes tens of milliseconds and cannot dodge them: its
median and its fastest run are both printed; on a loaded machine the ratio
is inflated, so record it at low load (``uptime``).
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import numpy as np

from vinerow.terramechanics.reference import reference_wheel
from vinerow.terramechanics.soils import get_soil
from vinerow.terramechanics.wheel import BRAKING_PANELS, GAUSS_ORDER, wheel_forces

RADIUS_M = 0.13
WIDTH_M = 0.08
LOADS_N = np.array([150.0, 144.0, 149.0, 145.0])
PEER_EPSREL = 1.49e-8  # scipy.integrate.quad's default tolerance: the "straightforward" peer


def per_call_us(fn: object, calls: int, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        for _ in range(calls):
            fn()  # type: ignore[operator]
        out.append((time.perf_counter_ns() - t0) / calls / 1e3)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=1001, help="timed batches per case (median reported)")
    parser.add_argument("--calls", type=int, default=20,
                        help="calls per batch; short batches (~0.1 ms) keep the scheduler's time slices of "
                             "other processes on the shared cores out of most batches")
    parser.add_argument("--ref-repeats", type=int, default=7, help="reference evaluations of the four wheels")
    parser.add_argument("--soil", default="sandy loam")
    parser.add_argument("--accuracy", action="store_true",
                        help="also print the Gauss-Legendre order study against adaptive quadrature")
    args = parser.parse_args()
    if args.accuracy:
        accuracy_study()
    soil = get_soil(args.soil)

    # compile + warm caches
    first = wheel_forces(soil, RADIUS_M, WIDTH_M, LOADS_N, 0.2)

    # a simulator-like sequence: slip and loads drift a little every step
    steps = 4096
    k = np.arange(steps)
    slip_seq = 0.2 + 0.02 * np.sin(k / 40.0)
    load_seq = LOADS_N[None, :] * (1.0 + 0.01 * np.sin(k / 25.0))[:, None]
    state = {"i": 0, "z": first.sinkage_m}

    def warm() -> None:
        i = state["i"] = (state["i"] + 1) % steps  # type: ignore[operator]
        f = wheel_forces(soil, RADIUS_M, WIDTH_M, load_seq[i], float(slip_seq[i]), sinkage_guess_m=state["z"])
        state["z"] = f.sinkage_m

    def cold() -> None:
        i = state["i"] = (state["i"] + 1) % steps  # type: ignore[operator]
        wheel_forces(soil, RADIUS_M, WIDTH_M, load_seq[i], float(slip_seq[i]))

    def reference() -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for w in LOADS_N:
                reference_wheel(soil, RADIUS_M, WIDTH_M, float(w), 0.2, epsrel=PEER_EPSREL)

    per_call_us(warm, args.calls, 3)  # warm-up
    per_call_us(cold, args.calls, 3)
    warm_runs: list[float] = []
    cold_runs: list[float] = []
    for _ in range(args.repeats):  # interleaved, so that load from other processes hits both alike
        warm_runs += per_call_us(warm, args.calls, 1)
        cold_runs += per_call_us(cold, args.calls, 1)
    warm_us = statistics.median(warm_runs)
    cold_us = statistics.median(cold_runs)
    ref_runs = per_call_us(reference, 1, args.ref_repeats)
    ref_us = statistics.median(ref_runs)
    ref_min_us = min(ref_runs)  # the least disturbed run: the conservative peer time

    # the two implementations agree on this case
    fast = wheel_forces(soil, RADIUS_M, WIDTH_M, LOADS_N, 0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref0 = reference_wheel(soil, RADIUS_M, WIDTH_M, float(LOADS_N[0]), 0.2)
    dp_err = abs(float(fast.drawbar_pull_n[0]) - ref0.drawbar_pull_n) / float(LOADS_N[0])

    print(f"vinerow terra benchmark: soil {soil.name!r}, r = {RADIUS_M} m, b = {WIDTH_M} m, 4 wheels, "
          f"Gauss-Legendre order {GAUSS_ORDER} per region")
    print(f"{'case':44s} {'median per call':>16s} {'target':>10s}")
    print(f"{'wheel_forces, warm start (previous sinkage)':44s} {warm_us:13.2f} us {'<= 10 us':>10s}")
    print(f"{'wheel_forces, cold start':44s} {cold_us:13.2f} us {'<= 15 us':>10s}")
    print(f"{'reference: scipy quad + brentq, 4 wheels':44s} {ref_us:13.0f} us   (fastest run {ref_min_us:.0f} us)")
    print(f"speed-up vs reference median: cold {ref_us / cold_us:,.0f}x, warm {ref_us / warm_us:,.0f}x; "
          f"vs its fastest run: cold {ref_min_us / cold_us:,.0f}x, warm {ref_min_us / warm_us:,.0f}x "
          "(target >= 5000x)")
    print(f"|drawbar pull fast - reference| / load = {dp_err:.1e}")


def accuracy_study() -> None:
    """Worst error of the fixed-order rule against scipy quad at the operating points of the table soils.

    For every carrying soil, the thesis wheel (and a 0.2 m wide one) at 60, 147 and 300 N and slips
    -0.5 .. 1 plus the drawbar-pull zero crossing, the entry angle is the reference's; errors are
    |fixed - adaptive| over max(|adaptive|, load) for forces (load * r for the torque).
    """
    import math

    from vinerow.errors import SoilError
    from vinerow.terramechanics.reference import reference_integrals
    from vinerow.terramechanics.soils import SOILS
    from vinerow.terramechanics.wheel import _integrals, _soil_constants, equilibrium_slip, gauss_nodes

    cases = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for soil in SOILS.values():
            for width in (0.08, 0.2):
                for load in (60.0, 147.0, 300.0):
                    try:
                        s0, _ = equilibrium_slip(soil, RADIUS_M, width, load)
                    except SoilError:
                        continue
                    for slip in (-0.5, -0.1, 0.0, 0.1, 0.3, 0.6, 1.0, s0):
                        try:
                            ref = reference_wheel(soil, RADIUS_M, width, load, slip)
                        except SoilError:
                            continue
                        want = reference_integrals(soil, RADIUS_M, width, ref.entry_angle_rad, slip, slip_angle_rad=0.1)
                        cases.append((soil, width, load, slip, ref.entry_angle_rad, want, slip == s0))
    print(f"\nGauss-Legendre order study: {len(cases)} operating points (table soils, b 0.08/0.2 m, 60-300 N)")
    print(f"(braking uses {BRAKING_PANELS} panels of the same order)")
    print(f"{'order':>5s} {'driving s >= 0':>15s} {'braking s < 0':>14s} {'at DP = 0':>10s}  worst case")
    for order in (3, 4, 5, 6, 8, 10, 12):
        nodes, weights = gauss_nodes(order)
        nodes_b, weights_b = gauss_nodes(order, panels=BRAKING_PANELS)
        worst = worst_zero = worst_drive = 0.0
        where = ""
        for soil, width, load, slip, th1, want, at_zero in cases:
            n, kc, kphi, c, tanphi, inv_k, gamma, d1, d2 = _soil_constants(soil)
            q = 1.0 - slip if slip >= 0 else 1.0 / max(1.0 + slip, 1e-12)
            fz, fx, tq, fy, fb, _, my, mb = _integrals(th1, RADIUS_M, n, kc / width + kphi, c, tanphi, inv_k, q, slip,
                                               0.4, 0.15, 0.0, math.tan(0.1), gamma, d1, d2,
                                               *((nodes, weights) if slip >= 0 else (nodes_b, weights_b)))
            rb = RADIUS_M * width
            got = (fz * rb, fx * rb, tq * RADIUS_M * rb, -(fy * rb + fb), -(my * RADIUS_M * rb + mb * RADIUS_M))
            scales = (load, load, load * RADIUS_M, load, load * RADIUS_M)
            errs = [abs(g - w) / max(abs(w), sc) for g, w, sc in zip(got, want, scales, strict=True)]
            if slip >= 0:
                worst_drive = max(worst_drive, *errs)
            if max(errs) > worst and slip < 0:
                worst = max(errs)
                what = ("F_N", "DP", "torque", "lateral", "M_S")[errs.index(worst)]
                where = f"{soil.name}, b {width}, {load:.0f} N, s {slip:.2f}, theta1 {th1:.2f}, {what}"
            if at_zero:
                worst_zero = max(worst_zero, errs[1])
        mark = "   <- GAUSS_ORDER" if order == GAUSS_ORDER else ""
        print(f"{order:5d} {worst_drive:15.1e} {worst:14.1e} {worst_zero:10.1e}  ({where}){mark}")


if __name__ == "__main__":
    main()
