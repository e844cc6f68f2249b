"""``vinerow terra``: sinkage, drawbar pull and driving torque of a rigid wheel on soft soil."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from vinerow.cli._args import add_command
from vinerow.cli._common import check_plot_path, finite_float, print_json
from vinerow.errors import ConfigError, InputError, SoilError

DESCRIPTION = """\
Steady-state Wong-Reece model of a driven rigid wheel on deformable soil (thesis chapter 2.2.2):
solve the sinkage for the wheel load, then integrate normal and shear stress over the contact
for the drawbar pull and the driving torque at the given slip (s = 1 - v/(r omega) driving,
s = r omega/v - 1 braking, in [-1, 1]).  Pick a table soil with --soil (Wong's Bekker
parameters) or give your own with --soil-params n,kc,kphi,c,phi_deg,K in the units
kc kN/m^(n+1), kphi kN/m^(n+2), c kPa, phi degrees, K metres.  --plot FILE draws drawbar pull,
torque and sinkage against slip from 0 to 0.6 (PNG, PDF or SVG by extension).  The output also
gives the equilibrium slip, where the drawbar pull is zero (steady driving on flat ground; 1.0
means the wheel digs in and the robot is stuck)."""

EPILOG = """\
examples:
  vinerow terra --soil "sandy loam" --radius 0.13 --width 0.08 --load 147 --slip 0.2 --json
  vinerow terra --soil-params 0.7,5.27,1515.04,1.72,29,0.025 --radius 0.13 --width 0.2 --load 147 --slip 0.2
  vinerow terra --soil "dry sand" --radius 0.13 --width 0.08 --load 147 --slip 0.2 --plot curves.png

--json prints ONE object with sinkage_m, drawbar_pull_N, torque_Nm and also soil, the inputs,
entry_angle_deg, lateral_force_N, steering_torque_Nm, equilibrium_slip, equilibrium_sinkage_m (and plot).

exit status: 0 computed, 2 bad input (unknown soil, non-positive radius/width/load, slip outside
[-1, 1], a load the soil cannot carry, bad --plot path)."""


def register(subparsers: Any) -> None:
    from vinerow.terramechanics.soils import SOILS

    summary = "wheel-soil model: sinkage, drawbar pull and torque of a rigid wheel"
    p = add_command(subparsers, "terra", summary, DESCRIPTION, EPILOG)
    soil = p.add_mutually_exclusive_group(required=True)
    soil.add_argument("--soil", metavar="NAME", help="table soil: " + ", ".join(repr(k) for k in SOILS))
    soil.add_argument(
        "--soil-params",
        metavar="n,kc,kphi,c,phi_deg,K",
        help="custom soil: six comma-separated numbers (kN/m^(n+1), kN/m^(n+2), kPa, degrees, m)",
    )
    p.add_argument("--density", type=finite_float, default=None, metavar="KG_M3",
                   help="bulk density of a --soil-params soil, for bulldozing (default 1600; table soils "
                        "carry their own)")
    p.add_argument("--radius", type=finite_float, required=True, metavar="R", help="wheel radius in metres")
    p.add_argument("--width", type=finite_float, required=True, metavar="B", help="wheel width in metres")
    p.add_argument("--load", type=finite_float, required=True, metavar="W", help="vertical wheel load in newtons")
    p.add_argument("--slip", type=finite_float, required=True, metavar="S", help="slip ratio in [-1, 1]")
    p.add_argument("--slip-angle", type=finite_float, default=0.0, metavar="DEG",
                   help="slip angle in degrees for the lateral force (default 0)")
    p.add_argument("--c1", type=finite_float, default=0.4, help="theta_m = (c1 + c2 s) theta_1 (default 0.4)")
    p.add_argument("--c2", type=finite_float, default=0.15, help="see --c1 (default 0.15)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", type=Path, metavar="FILE", default=None,
                   help="draw drawbar pull, torque and sinkage against slip 0..0.6 into FILE")
    p.set_defaults(func=run)


def parse_soil_params(text: str, density_kg_m3: float = 1600.0) -> Any:
    """The Soil of ``n,kc,kphi,c,phi_deg,K``."""
    from vinerow.terramechanics.soils import Soil

    parts = [t.strip() for t in text.split(",")]
    if len(parts) != 6:
        raise SoilError(f"--soil-params needs six comma-separated numbers n,kc,kphi,c,phi_deg,K; got {text!r}")
    try:
        values = [float(t) for t in parts]
    except ValueError:
        raise SoilError(f"--soil-params must be numbers, got {text!r}") from None
    n, kc, kphi, c, phi, k = values
    return Soil.from_params(n, kc, kphi, c, phi, k, density_kg_m3=density_kg_m3)


def run(args: argparse.Namespace) -> int:
    from vinerow.terramechanics.soils import get_soil
    from vinerow.terramechanics.wheel import WheelModel, equilibrium_slip, wheel_forces

    if args.soil is not None and args.density is not None:
        raise ConfigError("--density applies to --soil-params only; a table soil (--soil) has its own density")
    if args.plot is not None:
        check_plot_path(args.plot)  # before the work: a bad --plot loses nothing
    density = 1600.0 if args.density is None else args.density
    soil = get_soil(args.soil) if args.soil is not None else parse_soil_params(args.soil_params, density)
    model = WheelModel(c1=args.c1, c2=args.c2)
    if not abs(args.slip_angle) < 90.0:
        raise ConfigError(f"--slip-angle must be in (-90, 90) degrees, got {args.slip_angle}")
    f = wheel_forces(soil, args.radius, args.width, args.load, args.slip, model=model,
                     slip_angle_rad=math.radians(args.slip_angle))
    result = {
        "soil": soil.name,
        "radius_m": args.radius,
        "width_m": args.width,
        "load_N": args.load,
        "slip": args.slip,
        "slip_angle_deg": args.slip_angle,
        "c1": args.c1,
        "c2": args.c2,
        "sinkage_m": float(f.sinkage_m),
        "entry_angle_deg": math.degrees(float(f.entry_angle_rad)),
        "drawbar_pull_N": float(f.drawbar_pull_n),
        "torque_Nm": float(f.torque_nm),
        "lateral_force_N": float(f.lateral_force_n),
        "steering_torque_Nm": float(f.steering_torque_nm),
    }
    s_eq, z_eq = equilibrium_slip(soil, args.radius, args.width, args.load, model=model)
    result["equilibrium_slip"] = s_eq  # drawbar pull 0: steady driving on flat ground (1.0: stuck)
    result["equilibrium_sinkage_m"] = z_eq
    if args.plot is not None:
        result["plot"] = str(plot_slip_curves(args.plot, soil, args.radius, args.width, args.load, model, args.slip))
    if args.json:
        print_json(result)
    else:
        print(f"soil {soil.name}: wheel r = {args.radius} m, b = {args.width} m, load {args.load} N, slip {args.slip}")
        sinkage_mm = float(result["sinkage_m"]) * 1000.0  # type: ignore[arg-type]
        print(f"  sinkage      {sinkage_mm:9.2f} mm   (entry angle {result['entry_angle_deg']:.2f} deg)")
        print(f"  drawbar pull {result['drawbar_pull_N']:9.2f} N")
        print(f"  torque       {result['torque_Nm']:9.3f} N m")
        if args.slip_angle:
            print(f"  lateral      {result['lateral_force_N']:9.2f} N")
            print(f"  steering     {result['steering_torque_Nm']:9.3f} N m")
        stuck = "  (stuck: the wheel digs in)" if s_eq >= 1.0 else ""
        print(f"  equilibrium slip on flat ground (drawbar pull 0): {s_eq:.3f}{stuck}")
        if args.plot is not None:
            print(f"  plot         {result['plot']}")
    return 0


def plot_slip_curves(path: Path, soil: Any, radius_m: float, width_m: float, load_n: float, model: Any,
                     slip: float | None = None) -> Path:
    """Drawbar pull, torque and sinkage against slip from 0 to 0.6 into ``path`` (:mod:`vinerow.io.plots`)."""
    from vinerow.io.plots import figure_slip_curves

    if path.exists() and path.is_dir():
        raise InputError(f"--plot {path} is a folder")
    if not path.parent.exists():
        raise InputError(f"--plot {path}: folder {path.parent} does not exist")
    return figure_slip_curves(path, soil, radius_m, width_m, load_n, model, slip)
