"""``vinerow replay``: run the pipeline over the PointCloud2 frames of a ROS 1 or ROS 2 bag."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from vinerow.cli._common import (
    accept_negative_numbers,
    check_out_dir,
    finite_float,
    nonnegative_int,
    out_path,
    positive_float,
    print_json,
    progress_bar,
)
from vinerow.errors import BagError
from vinerow.io.recorded import INITIAL_STATES, RECORDED_CMD_VEL_TOPIC, RECORDED_DECISION_TOPIC

DESCRIPTION = """\
Replay a recorded bag without ROS: read ROS 1 .bag files or ROS 2 bags (a bag folder, or a
single .db3 or .mcap file), decode each sensor_msgs/PointCloud2 frame, fit the wall plane, run
the filter and the controller, and write frames.csv (stamp, raw and filtered distance and angle,
decision), fig_4_7.png (thesis Fig. 4.7) and replay.mcap (open it in Foxglove: tf, a decimated
cloud and the plane marker for the 3D panel, and the plane, row state, decisions and commands) into
--out.  Planes found but rejected (tilted, too few inliers, covering too little of the view...) are
counted by reason.  When the bag holds the robot's own decisions (--decision-topic) and commands
(--cmd-vel-topic), the replayed ones are compared with them.  Damaged bags are read as far as they
go; unreadable frames are counted as skipped."""

EPILOG = """\
examples:
  vinerow replay field_day1.bag                       # writes field_day1_replay/
  vinerow replay rosbag2_2024_05_01/ --topic /LatCam/depth/color/points --out runs/day1
  vinerow replay run.mcap --no-crop --threshold 0.02 --json > summary.json
  vinerow replay robot_run.bag --initial-state bag    # start where the robot's filter was

--json prints ONE object: bag, storage, topic, frames, frames_with_plane, frames_measured, rejected
({reason: count}: tilt, view_coverage, min_inliers, degenerate_support, ...), no_plane, skipped, fps,
decisions, recorded ({decisions, commands}: agreement with the robot's recorded ones, or null),
initial_state, per_frame (a list in bag order of {stamp, normal, offset, inliers}, null plane fields
where no plane was found), outputs and warnings.  The progress bar goes to stderr (quiet in logs;
--no-progress turns it off).

exit status: 0 replayed (also when some frames were skipped: see "skipped" and the warnings),
1 an output could not be written (nothing is left half-written: the files are staged and renamed into
place), 2 bad input (no such bag, not a bag, missing topic, no readable frame, bad or empty --out,
a bad option value, --initial-state bag on a bag without a recorded estimate), 130 interrupted
(nothing is written)."""


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("replay", help="run the pipeline over a recorded ROS 1/ROS 2 bag",
                              description=DESCRIPTION, epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    accept_negative_numbers(p)
    p.add_argument("bag", type=Path, metavar="BAG", help=".bag, .db3, .mcap or a ROS 2 bag folder")
    p.add_argument("--topic", metavar="T", default=None,
                   help="PointCloud2 topic (default: /LatCam/depth/color/points, or the only cloud topic)")
    p.add_argument("--out", type=out_path, metavar="DIR", default=None,
                   help="folder for frames.csv, fig_4_7.png and replay.mcap (default: BAG name + _replay)")
    p.add_argument("--json", action="store_true", help="print a JSON summary with per-frame planes on stdout")
    p.add_argument("--threshold", type=positive_float, default=0.01, metavar="M",
                   help="RANSAC inlier distance in metres (thesis B.3: 0.01)")
    p.add_argument("--no-crop", action="store_true", help="fit the whole cloud (no thesis crop box)")
    p.add_argument("--crop-z", type=finite_float, nargs=2, metavar=("MIN", "MAX"), default=None,
                   help="crop box depth interval in metres, camera frame (thesis B.3: 0.1 1.0)")
    p.add_argument("--crop-y", type=finite_float, nargs=2, metavar=("MIN", "MAX"), default=None,
                   help="crop box vertical interval in metres, camera frame, y down (thesis B.3: -0.6 0.3)")
    p.add_argument("--seed", type=nonnegative_int, default=0, metavar="N", help="RANSAC random seed (default 0)")
    p.add_argument("--initial-state", choices=INITIAL_STATES, default="fresh",
                   help="fresh: the thesis filter starts at its x0 (default); bag: at the robot's first recorded "
                        "estimate on --decision-topic, the controller's flags where its decision left them (an "
                        "error if the bag has none)")
    p.add_argument("--decision-topic", type=topic_name, metavar="T", default=RECORDED_DECISION_TOPIC,
                   help=f"the robot's recorded decisions, std_msgs/String JSON of the motion node "
                        f"(default {RECORDED_DECISION_TOPIC}); compared with the replayed ones when present")
    p.add_argument("--cmd-vel-topic", type=topic_name, metavar="T", default=RECORDED_CMD_VEL_TOPIC,
                   help=f"the robot's recorded velocity command, geometry_msgs/Twist (default "
                        f"{RECORDED_CMD_VEL_TOPIC}); compared when the decisions carry no command")
    p.add_argument("--cloud-stride", type=nonnegative_int, metavar="N", default=8,
                   help="replay.mcap gets every N-th pixel of the cloud in both directions, at most "
                        "5 clouds per second of the bag (default 8; 0: no cloud)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run)


def topic_name(text: str) -> str:
    """A ROS graph name as a bag stores it: absolute, no spaces."""
    if not text.startswith("/") or len(text) < 2 or any(c.isspace() for c in text):
        raise argparse.ArgumentTypeError(f"{text!r} is not a topic name (absolute, like /cmd_vel)")
    return text


def plane_config_from_args(args: argparse.Namespace) -> Any:
    """The PlaneConfig of the plane options: exactly ``vinerow plane``'s."""
    from vinerow.cli.plane import config_from_args

    return config_from_args(args)


def default_out_dir(bag: Path) -> Path:
    """``run.bag`` -> ``run_replay/`` beside it (``field.day1.mcap`` -> ``field.day1_replay/``, a ROS 2 bag
    folder ``run/`` -> ``run_replay/``): only the bag's own extension is dropped."""
    bag = Path(bag)
    name = bag.stem if bag.suffix.lower() in (".bag", ".db3", ".mcap") else bag.name
    return bag.parent / f"{name or 'bag'}_replay"


def run(args: argparse.Namespace) -> int:
    from vinerow.io.atomic import OutputFolder
    from vinerow.io.replay import replay_bag, write_outputs

    config = plane_config_from_args(args)
    if not args.bag.exists():
        raise BagError(f"{args.bag}: no such bag")
    # The output folder is checked before the replay (a bad --out loses no work) and made after it.
    out_dir = check_out_dir(args.out if args.out is not None else default_out_dir(args.bag))
    bar: Any = None

    def on_start(report: Any) -> None:
        nonlocal bar
        bar = progress_bar(total=report.expected, unit="frame", desc=report.topic, enabled=not args.no_progress)

    def progress(_frame: Any) -> None:
        if bar is not None:
            bar.update(1)

    try:
        result = replay_bag(args.bag, topic=args.topic, plane_config=config, seed=args.seed,
                            progress=progress, on_start=on_start, initial_state=args.initial_state,
                            decision_topic=args.decision_topic, cmd_vel_topic=args.cmd_vel_topic,
                            cloud_stride=args.cloud_stride)
    finally:
        if bar is not None:
            bar.close()
    # all files or none (a full disk, Ctrl-C): staged, then renamed into place, frames.csv last
    folder = OutputFolder(out_dir, last=("frames.csv",))
    with folder as staging:
        staged = write_outputs(result, staging)
    outputs = type(staged)(csv=folder.final(staged.csv), plot=folder.final(staged.plot), mcap=folder.final(staged.mcap))
    summary = result.summary()
    summary["outputs"] = {"csv": str(outputs.csv), "plot": str(outputs.plot), "mcap": str(outputs.mcap)}
    if args.json:
        print_json(summary)
    else:
        print_summary(result, summary)
        print(f"wrote {outputs.csv}, {outputs.plot}, {outputs.mcap}")
    return 0


def print_summary(result: Any, summary: dict[str, Any]) -> None:
    """The human summary: counts, rejected planes, the comparison with the recording, warnings."""
    rep = result.report
    rejected = summary["rejected"]
    why = f" ({', '.join(f'{k} {n}' for k, n in rejected.items())})" if rejected else ""
    print(f"{rep.path}: {summary['frames']} frames from {rep.topic} ({rep.storage}), "
          f"{summary['frames_with_plane']} with a plane, {sum(rejected.values())} of them rejected{why}, "
          f"{summary['frames_measured']} measured, {rep.skipped} skipped, {summary['fps']:.1f} frames/s")
    for agreement in (result.decision_agreement, result.command_agreement):
        if agreement is not None:
            print(agreement.line())
    note = result.initial_state_note()
    print(note)
    warnings = [*rep.warnings[:10], *(w for w in result.replay_warnings() if w != note)]  # the note is printed
    for w in warnings:
        print(f"  warning: {w}")
