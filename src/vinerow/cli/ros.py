"""``vinerow ros``: start the ROS 1 nodes (Debian's rospy), print the URDF, or bring the whole pipeline up."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import socket
import sys
import xmlrpc.client
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from vinerow.errors import ConfigError, RosUnavailable

DESCRIPTION = """\
Run vinerow's ROS 1 nodes with the thesis's topics (all remappable with from:=to, private
parameters with _name:=value):

  plane     plane detection: /LatCam/depth/color/points -> /wallinfo/LatCam_frame, /wallinfo/pc
  motion    motion control: /wallinfo/LatCam_frame + tf -> cmd_vel, wall point and polygon
  joy       control joy: /joy + cmd_vel -> /robo_explorer/cmd_vel, io_status, state (+ rosbag record)
  gamepad   evdev gamepad -> /joy (sensor_msgs/Joy)
  odom      odometry: /robo_explorer/enc + state -> /robo_explorer/odom and tf odom -> base_link
  sim       the simulator as the robot: camera, laser, encoders, scripted joystick out; cmd_vel, io in
  urdf      print the robot's URDF (from RobotGeometry and CameraMount); --camera-chain: with the optical chain
  up        start robot_state_publisher with the URDF and the nodes above, supervised (see below)
  env       print the shell lines that let rostopic, rosmsg, rosbag see vinerow's messages:
            eval "$(vinerow ros env)"
  launch-file  print the path of the roslaunch file (roslaunch $(vinerow ros launch-file), after env)

Needs a running roscore (ROS_MASTER_URI) and Debian's ROS 1 packages (scripts/install.sh --ros)."""

EPILOG = """\
examples:
  vinerow ros urdf > robo_explorer.urdf
  vinerow ros up                                   # robot_state_publisher + plane, motion, joy, odom
  vinerow ros up plane motion                      # only these nodes
  vinerow ros up --respawn --record-max-mb 2000    # restart a node that dies; record toggle budget 2 GB
  vinerow ros up --camera-chain plane motion       # no RealSense driver: publish the optical chain too
  eval "$(vinerow ros env)"; rostopic echo -n 1 /wallinfo/LatCam_frame; rosmsg show vinerow/Wall
  roslaunch $(vinerow ros launch-file) joy:=false
  vinerow ros plane _threshold:=0.02 /LatCam/depth/color/points:=/camera/depth/points
  vinerow sim --ros --scenario straight            # the simulated robot on the same topics

Every command except urdf, env and launch-file first checks that the ROS master answers
(ROS_MASTER_URI, or __master:=URI) and says so in one line if it does not.  Ctrl-C stops the node.

up: one line per started and stopped process, their output prefixed with [node name]; SIGINT, SIGTERM
and SIGHUP stop every child within 2 s (SIGINT, SIGKILL after 1.5 s), the control joy node publishing
a zero command last; a child that dies is named and 'up' stops the rest and exits 1 (--respawn:
restarts it).  Arguments with := (remappings) go to every node.

exit status: 0 stopped normally, 1 a node died (up), 2 rospy missing, no ROS master, bad arguments."""

NODES = ("plane", "motion", "joy", "gamepad", "odom", "sim")
TOOLS = ("urdf", "up", "env", "launch-file")


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("ros", help="run the ROS 1 nodes (plane, motion, joy, gamepad, odom, sim, up, urdf)",
                              description=DESCRIPTION, epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("node", nargs="?", choices=(*NODES, *TOOLS), help="what to run")
    p.add_argument("ros_args", nargs=argparse.REMAINDER,
                   help="ROS remappings and private parameters (a:=b, _threshold:=0.02); for 'up': its options "
                        "(--respawn, --camera-chain, --no-camera-chain, --record-max-mb MB), node names, remappings; "
                        "for 'urdf': --camera-chain; for 'env': --cache DIR")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.node is None:  # argparse would also call the REMAINDER "required"
        raise ConfigError(f"say what to run: one of {', '.join((*NODES, *TOOLS))} (see 'vinerow ros --help')")
    if args.node == "urdf":
        from vinerow.ros.urdf import robot_urdf

        opts = _tool_parser("urdf", ("--camera-chain",)).parse_args(args.ros_args)
        sys.stdout.write(robot_urdf(camera_chain=opts.camera_chain))
        return 0
    if args.node == "launch-file":
        from vinerow.ros.env import launch_file

        _tool_parser("launch-file", ()).parse_args(args.ros_args)
        print(launch_file())
        return 0
    from vinerow.ros._node import import_rospy

    rospy = import_rospy()  # RosUnavailable (a VinerowError: one line, exit 2) when rospy is missing
    if args.node == "env":
        return print_env(args.ros_args)
    if args.node == "up":
        return run_up(args.ros_args)
    check_master(args.ros_args)
    module = importlib.import_module(f"vinerow.ros.{args.node}_node")
    try:
        rc: int = module.main(args.ros_args)
    except rospy.exceptions.ROSException as exc:  # e.g. ROSInitException: the master went away
        raise RosUnavailable(f"ROS: {exc}") from None
    if sys.argv[1:3] == ["ros", args.node]:  # this process is the node (python -m vinerow ros <node>)
        exit_now(rc)
    return rc


def exit_now(rc: int) -> None:
    """End a node's process after rospy has shut down, without the interpreter's teardown.

    Collecting the garbage of numba, scipy and matplotlib at exit takes 0.8 s on
    this machine, more than the rest of the shutdown; ``vinerow ros up`` must stop
    every node within 2 s.  Logs and output are flushed first.
    """
    import logging

    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(rc)


class _ToolParser(argparse.ArgumentParser):
    """The options of urdf, up, env and launch-file (after the node word; 'vinerow ros --help' lists them)."""

    def error(self, message: str) -> NoReturn:
        raise ConfigError(f"{self.prog}: {message} (see 'vinerow ros --help')")


def _tool_parser(name: str, flags: Sequence[str]) -> argparse.ArgumentParser:
    p = _ToolParser(prog=f"vinerow ros {name}", add_help=False)
    for f in flags:
        p.add_argument(f, action="store_true")
    return p


def print_env(argv: Sequence[str]) -> int:
    """``vinerow ros env [--cache DIR]``: build the generated ROS package once, print the shell lines."""
    from vinerow.ros.env import env_script, message_workspace

    p = _tool_parser("env", ())
    p.add_argument("--cache", type=Path, default=None)
    opts = p.parse_args(argv)
    sys.stdout.write(env_script(message_workspace(opts.cache)))
    return 0


def run_up(argv: Sequence[str]) -> int:
    """``vinerow ros up [--respawn] [--[no-]camera-chain] [--record-max-mb MB] [node ...] [a:=b ...]``."""
    p = _tool_parser("up", ("--respawn",))
    chain = p.add_mutually_exclusive_group()
    chain.add_argument("--camera-chain", dest="camera_chain", action="store_const", const=True, default=None)
    chain.add_argument("--no-camera-chain", dest="camera_chain", action="store_const", const=False)
    p.add_argument("--record-max-mb", type=float, default=None)
    p.add_argument("words", nargs="*")
    opts = p.parse_args(argv)
    remaps = [w for w in opts.words if ":=" in w]
    nodes = [w for w in opts.words if ":=" not in w]
    check_master(remaps)
    from vinerow.ros.launch import bring_up

    node_args = {} if opts.record_max_mb is None else {"joy": [f"_record_max_mb:={float(opts.record_max_mb)}"]}
    rc = bring_up(nodes or None, respawn=opts.respawn, camera_chain=opts.camera_chain, ros_args=remaps,
                  node_args=node_args)
    if sys.argv[1:3] == ["ros", "up"]:  # this process is `vinerow ros up`: its children are gone, end now
        exit_now(rc)
    return rc


def master_uri(ros_args: Sequence[str]) -> str:
    """The master a node would use: ``__master:=URI`` among the arguments, else ROS_MASTER_URI (or the default)."""
    for a in ros_args:
        if a.startswith("__master:="):
            return a.split(":=", 1)[1]
    return os.environ.get("ROS_MASTER_URI") or "http://localhost:11311/"


def check_master(ros_args: Sequence[str], timeout_s: float = 3.0) -> None:
    """Raise :class:`RosUnavailable` in one line if no ROS master answers (rospy would wait or die with a traceback).

    Asks the master's XML-RPC API for its pid (``getPid``) with the standard library, so that only
    ``vinerow.ros`` imports ROS packages (tests/test_architecture.py).
    """
    uri = master_uri(ros_args)
    old = socket.getdefaulttimeout()
    socket.setdefaulttimeout(timeout_s)
    try:
        answer: Any = xmlrpc.client.ServerProxy(uri).getPid("/vinerow_cli")
        if not isinstance(answer, list) or not answer or answer[0] != 1:
            raise OSError(f"the master answered getPid with {answer!r}")
    except Exception as exc:  # socket errors, XML-RPC faults, bad URIs: all mean "no usable master"
        reason = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
        raise RosUnavailable(f"no ROS master at {uri} ({reason}); start one with roscore or set "
                             "ROS_MASTER_URI") from None
    finally:
        socket.setdefaulttimeout(old)


def run_sim_bridge(args: argparse.Namespace) -> int:
    """``vinerow sim --ros``: the simulator bridge with the scenario, seed, world and time of ``vinerow sim``."""
    from vinerow.ros._node import import_rospy

    import_rospy()
    check_master([])
    from vinerow.ros.sim_node import main as sim_main

    ros_args = [f"_scenario:={args.scenario}", f"_seed:={args.seed}"]
    if getattr(args, "world", None) is not None:
        ros_args.append(f"_world:={args.world}")
    if getattr(args, "max_time", None) is not None:
        ros_args.append(f"_max_time:={float(args.max_time)}")
    return sim_main(ros_args)
