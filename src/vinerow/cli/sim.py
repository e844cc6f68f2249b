"""``vinerow sim``: run the row follower in closed loop in the simulated vineyard and report."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from vinerow.cli._common import (
    check_choice,
    check_out_dir,
    existing_file,
    nonnegative_int,
    out_path,
    positive_float,
    print_json,
    progress_bar,
    warn_speed_above_limit,
)
from vinerow.errors import InputError

DEFAULT_OUT = Path("vinerow-sim")

DESCRIPTION = """\
Simulate the thesis robot in a virtual vineyard and close the loop through the whole row
follower: a ray-cast RealSense D435 (640x480 at 30 Hz, noise growing with z^2, dropouts,
optional outdoor artefacts), the plane fit, a Kalman filter, a controller, the control-joy
arbiter (10 Hz) and the 4WS vehicle (100 Hz physics).  Time is simulated, never slept; the
same --seed gives the same run.  With no arguments: the default scenario (follow the left face
of row 0 of a 4-row block to its end at 0.6 m, firm soil) with vinerow's best chain, the
tracking controller and the constant-velocity Kalman filter (tracking/cv), a progress bar on
stderr, a metrics table on stdout and a report in ./vinerow-sim/.  The faithful reproduction of
the thesis is --controller thesis --filter thesis (B.4 controller, B.7 filter); --baseline runs
it beside the chosen chain on the same world and seed and prints both columns."""

# `vinerow sim --help` lists these without importing the simulator (tests/cli/test_cli_sim.py checks them
# against vinerow.sim.scenarios.SCENARIOS).
SCENARIO_NAMES = ("default", "straight", "curved", "gaps", "noisy", "dropouts", "sun", "block", "block_gaps",
                  "endurance", "endurance_clean", "soft", "soft-sand", "random")
BASELINE = ("thesis", "thesis")  # controller, filter: the thesis's own chain

EPILOG = """\
scenarios: {scenarios}

examples:
  vinerow sim                                         # tracking/cv on the default scenario
  vinerow sim --baseline                              # and the thesis chain beside it
  vinerow sim --controller thesis --filter thesis     # the thesis, reproduced
  vinerow sim --scenario curved --controller tracking --filter cv --speed 0.5 --seed 3 --out runs/curved
  vinerow sim --world my_block.json --json
  vinerow sim --scenario block --controller mission   # whole block (row ends, headland turns)
  vinerow sim --scenario block --world W.json --plan P.yaml   # a mission from a user's plan

--out DIR writes trajectory.csv (t,x,y,yaw,mode,... ground truth, world frame), world.json (the world
with every canopy face polyline and the followed face), metrics.json, trajectory.png,
distance_angle.png, timeline.png and report.html (with --baseline, the baseline's in DIR/baseline/).
A bad --out (a file, an unwritable place) is refused before the run.  The progress bar (with the time
left) goes to stderr: on a terminal it redraws in place; in a log or a pipe it writes a line at most
every 15 s.  The first run compiles the kernels (about 20 s, said on stderr); later runs load them
from the cache (~/.cache/vinerow/numba).

exit status: 0 run completed, 1 the robot collided, 2 bad input (unknown name, bad world or plan file, bad --out),
130 interrupted (Ctrl-C; nothing is written)."""


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "sim",
        help="closed-loop simulation of the row follower in a virtual vineyard",
        description=DESCRIPTION,
        epilog=EPILOG.format(scenarios=", ".join(SCENARIO_NAMES)),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--scenario", default="default", metavar="NAME", help="built-in scenario (default: default)")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="seed of the world and the noise (default 0)")
    p.add_argument("--out", type=out_path, default=None, metavar="DIR",
                   help=f"output folder (default ./{DEFAULT_OUT}/ unless --json)")
    p.add_argument("--json", action="store_true",
                   help="print the metrics as one JSON object on stdout (no table; the progress bar only if "
                        "stderr is a terminal)")
    p.add_argument("--world", type=existing_file, default=None, metavar="FILE",
                   help="a world file (JSON, docs/world-format.md) instead of the scenario's world")
    p.add_argument("--plan", type=existing_file, default=None, metavar="FILE",
                   help="the block plan of a mission (JSON or YAML, docs/plan-format.md); default: the plan a user "
                        "would write for the world (rows, spacing to 0.1 m, headland; no end points)")
    p.add_argument("--controller", default=None, metavar="NAME",
                   help="thesis | tracking | mission (tracking with row ends and headland turns over every row "
                        "side; default: the scenario's)")
    p.add_argument("--filter", default=None, metavar="NAME", help="thesis | cv | none (default: the scenario's)")
    p.add_argument("--baseline", action="store_true",
                   help="also run the thesis chain (--controller thesis --filter thesis) on the same world and "
                        "seed and print both columns (single-row scenarios; the default scenario's own chain is "
                        "tracking/cv)")
    p.add_argument("--speed", type=positive_float, default=None, metavar="M_PER_S",
                   help="forward speed of the controller (default: thesis 0.2, tracking 0.5)")
    p.add_argument("--max-time", type=positive_float, default=None, metavar="S",
                   help="end the run after this much simulated time (default: the scenario's)")
    p.add_argument("--fault", action="append", default=None, metavar="FAULT",
                   help="inject a fault, KIND[@WHEEL][:START_S[:PARAM]] (repeatable; added to the world's "
                        "faults): camera_stop, camera_freeze, camera_late (PARAM delay_s), camera_burst "
                        "(period_s), encoder_stuck, encoder_backwards, drive_fail (fraction), drive_slip (extra), "
                        "mode_stuck, gamepad_unplugged, clock_jump (seconds), none; WHEEL RL|RR|FR|FL (default "
                        "FL), START_S default 5 (docs/reliability.md, 'Faults in the field')")
    p.add_argument("--full-frames", action="store_true",
                   help="render every pixel to full range (slower; default renders what the crop box can use)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--ros", action="store_true",
                   help="software in the loop: be the robot on the ROS 1 topics (camera, laser, encoders, joystick "
                        "out; /robo_explorer/cmd_vel in) for the real nodes (vinerow ros up); needs a roscore")
    p.set_defaults(func=run)


CONTROLLER_TEXT = {"tracking": "tracking controller", "thesis": "thesis controller B.4",
                   "mission": "mission: tracking controller, row ends, headland turns"}
FILTER_TEXT = {"cv": "constant-velocity Kalman filter with odometry", "thesis": "thesis filter B.7",
               "none": "no filter"}


def run(args: argparse.Namespace) -> int:
    if args.ros:  # docs/ros.md: the simulator bridge lives in vinerow.ros
        from vinerow.cli.ros import run_sim_bridge

        return run_sim_bridge(args)
    from vinerow._runtime import compile_notice
    from vinerow.io.report import write_run
    from vinerow.pipeline import CONTROLLERS, FILTERS
    from vinerow.sim.metrics import metrics_table
    from vinerow.sim.scenarios import get_scenario
    from vinerow.sim.world import load_world

    # Everything that can be refused is refused before the run: a bad name or --out costs nothing.
    scenario = get_scenario(args.scenario)
    check_choice(args.controller, CONTROLLERS.names(), "controller", "--controller")
    check_choice(args.filter, FILTERS.names(), "filter", "--filter")
    if args.baseline and (scenario.mission or CONTROLLERS.needs_map(args.controller or "")):
        what = f"scenario {args.scenario!r}" if scenario.mission else f"--controller {args.controller}"
        raise InputError(f"--baseline: the thesis chain follows one row side; {what} is a whole-block mission")
    warn_speed_above_limit("sim", args.speed)
    mission = scenario.mission or CONTROLLERS.needs_map(args.controller or "")
    plan = _plan(args.plan, mission)
    world = _load_world(args.world, load_world) if args.world is not None else None
    if args.fault:
        world = _with_faults(world, scenario, args)
    out_dir: Path | None = args.out if args.out is not None else (None if args.json else DEFAULT_OUT)
    if out_dir is not None:
        check_out_dir(out_dir)
    compile_notice("sim")
    result = _simulate(args, world, args.controller, args.filter, "simulating", plan)
    baseline = _simulate(args, world, *BASELINE, "baseline") if args.baseline else None
    paths: dict[str, Path] = {}
    if out_dir is not None:  # all files or none: staged, then renamed into place, metrics.json last
        from vinerow.io.atomic import OutputFolder

        folder = OutputFolder(out_dir, last=("metrics.json",))
        with folder as staging:
            staged = write_run(result, staging, baseline_metrics=baseline.metrics if baseline is not None else None)
            if baseline is not None:
                write_run(baseline, staging / "baseline")
            paths = {name: folder.final(p) for name, p in staged.items()}
    if args.json:
        print_json(result.metrics if baseline is None else {**result.metrics, "baseline": baseline.metrics})
    else:
        print(chain_line(result.metrics, "chain"))
        if baseline is None:
            print(metrics_table(result.metrics))
        else:
            print(chain_line(baseline.metrics, "baseline"))
            print(two_column_table(result.metrics, baseline.metrics, metrics_table))
        if out_dir is not None:
            print(f"\nreport: {paths['report'].resolve()}")
            print(f"files:  {', '.join(p.name for p in paths.values())} in {out_dir.resolve()}")
    return 1 if result.metrics.get("collisions", 0) else 0


def _plan(path: Path | None, mission: bool) -> Any:
    """The ``--plan`` file's plan (refused for a single-row run); None, said on stderr, for a mission without one."""
    if path is None:
        if mission:
            print("vinerow sim: no --plan: the mission runs on the plan a user would write for the world (rows, "
                  "spacing rounded to 0.1 m, headland width; no end points, no row length)", file=sys.stderr)
        return None
    if not mission:
        raise InputError("--plan: only a whole-block mission follows a plan (--scenario block, --controller mission)")
    from vinerow.io.plan import load_plan

    return load_plan(path)


def _simulate(args: argparse.Namespace, world: Any, controller: str | None, filter_name: str | None,
              label: str, plan: Any = None) -> Any:
    """One closed-loop run of ``args.scenario`` with a progress bar (percent of the simulated time, ETA)."""
    from vinerow.sim.scenarios import run_scenario

    bar = None
    progress = None
    # With --json stdout holds only the metrics; the bar (stderr) is shown then only to a person at a terminal.
    if not args.no_progress and (not args.json or sys.stderr.isatty()):
        bar = progress_bar(total=100, desc=label, unit="%",
                           bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}")

        def progress(t_s: float, total_s: float) -> None:
            assert bar is not None
            done = min(100, int(100 * t_s / total_s)) if total_s > 0 else 100
            if done > bar.n:
                bar.update(done - bar.n)  # update() honours mininterval; refresh() would redraw every call
    try:
        return run_scenario(args.scenario, seed=args.seed, controller=controller, filter_name=filter_name,
                            speed_mps=args.speed, world=world, max_time_s=args.max_time,
                            full_frames=args.full_frames, progress=progress, plan=plan)
    finally:
        if bar is not None:
            bar.close()


def chain_line(metrics: dict[str, Any], role: str) -> str:
    """``chain: tracking/cv (tracking controller, constant-velocity Kalman filter with odometry)``."""
    ctrl, filt = str(metrics.get("controller")), str(metrics.get("filter"))
    text = f"{role}: {ctrl}/{filt} ({CONTROLLER_TEXT.get(ctrl, ctrl)}, {FILTER_TEXT.get(filt, filt)})"
    if (ctrl, filt) == BASELINE:
        return text + ", the thesis reproduced"
    return text


def two_column_table(main: dict[str, Any], baseline: dict[str, Any], metrics_table: Any) -> str:
    """The metrics of two runs side by side, each value formatted as ``metrics_table`` formats it."""
    def cell(metrics: dict[str, Any], key: str) -> str:
        return metrics_table({key: metrics[key]})[len(key):].strip() if key in metrics else "-"

    keys = [*main, *(k for k in baseline if k not in main)]
    rows = [(k, cell(main, k), cell(baseline, k)) for k in keys]
    head = ("", f"{main.get('controller')}/{main.get('filter')}",
            f"baseline {baseline.get('controller')}/{baseline.get('filter')}")
    w0 = max(len(r[0]) for r in [head, *rows])
    w1 = max(len(r[1]) for r in [head, *rows])
    return "\n".join(f"{k:<{w0}}  {a:<{w1}}  {b}".rstrip() for k, a, b in [head, *rows])


def _with_faults(world: Any, scenario: Any, args: argparse.Namespace) -> Any:
    """The world (the scenario's for ``--seed`` if none was given) with the ``--fault`` faults added."""
    from dataclasses import replace

    from vinerow.sim.faults import MAX_FAULTS, parse_fault
    from vinerow.sim.world import World

    faults = tuple(parse_fault(text) for text in args.fault)
    spec = world.spec if world is not None else scenario.world(args.seed)
    if len(spec.faults) + len(faults) > MAX_FAULTS:
        raise InputError(f"--fault: at most {MAX_FAULTS} faults in a run")
    return World.from_spec(replace(spec, faults=spec.faults + faults))


def _load_world(path: Path, load_world: Any) -> Any:
    """``load_world`` with a binary or non-UTF-8 file refused in one line (the loader lets UnicodeDecodeError out)."""
    try:
        return load_world(path)
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a world file (not UTF-8 text; expected JSON, docs/world-format.md)") from None
