"""Soft-soil scenarios (issue 6): inter-rows of soft soil with wetter patches, firm headlands.

``soft``: the 4-row block of ``default``, the alleys (the rows' extent in x)
of Wong's *clayey soil* (Thailand, 38 % moisture) with patches of *wet
clayey soil* (55 %) every few metres, each under one wheel track of the
followed alley (alternately the right and the left wheels, seeded lengths
and positions), headlands firm.  ``soft-sand``: the same on *sandy loam*
with *wet sandy loam* patches.  The thesis's robot (wheels r 0.13 m, b
0.08 m, about 147 N each) cannot be carried by the wet clayey patches and
slips about 0.73 on the clayey soil; see docs/soft-soil.md.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from vinerow.sim.world import SoilRegion, WorldSpec, block_spec

ALLEY_Y_M = (0.0, 2.5)  # the followed alley: between row 0 (y = 0) and row 1 (y = 2.5)
WHEEL_TRACK_SPLIT_Y_M = 0.85  # about the robot's centre line at 0.6 m from row 0's left face


def soft_block_spec(
    seed: int = 0,
    soil: str = "clayey soil",
    patch_soil: str | None = "wet clayey soil",
    length_m: float = 30.0,
    rows: int = 4,
    patch_every_m: float = 4.0,
    patch_length_m: tuple[float, float] = (0.8, 1.6),
    name: str = "soft",
) -> WorldSpec:
    """The block with soft inter-rows (x in [0, length]) and firm headlands; seeded wet patches in alley 0."""
    base = block_spec(seed=seed, rows=rows, length_m=length_m, name=name)
    spacing = 2.5
    y_lo, y_hi = -0.5 * spacing, (rows - 1) * spacing + 0.5 * spacing
    regions = [SoilRegion(soil, ((0.0, y_lo), (length_m, y_lo), (length_m, y_hi), (0.0, y_hi)))]
    if patch_soil is not None:
        rng = np.random.default_rng([seed, 6])
        x = 3.0
        left = bool(rng.integers(2))
        while x < length_m - 1.0:
            start = x + float(rng.uniform(0.0, 1.0))
            end = min(length_m, start + float(rng.uniform(*patch_length_m)))
            ya, yb = (WHEEL_TRACK_SPLIT_Y_M, ALLEY_Y_M[1]) if left else (ALLEY_Y_M[0], WHEEL_TRACK_SPLIT_Y_M)
            regions.append(SoilRegion(patch_soil, ((start, ya), (end, ya), (end, yb), (start, yb))))
            left = not left
            x += patch_every_m
    return replace(base, soil_regions=tuple(regions))


# (name, description, seed -> world) of each soft-soil scenario; vinerow.sim.scenarios makes them Scenario entries
SOIL_SCENARIOS: tuple[tuple[str, str, Callable[[int], WorldSpec]], ...] = (
    ("soft", "alleys of clayey soil with wet patches under one wheel track, firm headlands "
     "(the thesis's outdoor failure, docs/soft-soil.md)", lambda seed: soft_block_spec(seed)),
    ("soft-sand", "alleys of sandy loam with wet sandy loam patches, firm headlands",
     lambda seed: soft_block_spec(seed, soil="sandy loam", patch_soil="wet sandy loam", name="soft-sand")),
)
