"""Benchmark: four wheels at one slip, sinkage solve included, through the public API.

    taskset -c 0 .venv/bin/python bench/terra.py [--repeats N]

Targets (issue 6): median <= 10 us warm-started from the previous step (as a
simulator does: the previous sinkage passed as ``sinkage_guess_m`` while the
slip and loads drift), <= 15 us cold, and >= 5000x faster than the
straightforward scipy quad + brentq implementation measured in the same run.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import numpy as np

from vinerow.terramechanics.reference import reference_wheel
from vinerow.terramechanics.soils import get_soil
from vinerow.terramechanics.wheel import GAUSS_ORDER, wheel_forces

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
    parser.add_argument("--repeats", type=int, default=41, help="timed batches per case (median reported)")
    parser.add_argument("--calls", type=int, default=500, help="calls per batch")
    parser.add_argument("--ref-repeats", type=int, default=7, help="reference evaluations of the four wheels")
    parser.add_argument("--soil", default="sandy loam")
    args = parser.parse_args()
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
    ref_us = statistics.median(per_call_us(reference, 1, args.ref_repeats))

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
    print(f"{'reference: scipy quad + brentq, 4 wheels':44s} {ref_us:13.0f} us {'':>10s}")
    print(f"speed-up vs reference: cold {ref_us / cold_us:,.0f}x, warm {ref_us / warm_us:,.0f}x (target >= 5000x)")
    print(f"|drawbar pull fast - reference| / load = {dp_err:.1e}")


if __name__ == "__main__":
    main()
