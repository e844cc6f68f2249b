"""``vinerow ros``: start the ROS 1 nodes (Debian's rospy), print the URDF, or bring the whole pipeline up."""

from __future__ import annotations

import argparse
import importlib
import os
import socket
import sys
import xmlrpc.client
from collections.abc import Sequence
from typing import Any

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
  urdf      print the robot's URDF (from RobotGeometry and CameraMount)
  up        start robot_state_publisher with the URDF and the nodes above (Ctrl-C stops them all)

Needs a running roscore (ROS_MASTER_URI) and Debian's ROS 1 packages (scripts/install.sh --ros)."""

EPILOG = """\
examples:
  vinerow ros urdf > robo_explorer.urdf
  vinerow ros up                                   # robot_state_publisher + plane, motion, joy, odom
  vinerow ros up plane motion                      # only these nodes
  vinerow ros plane _threshold:=0.02 /LatCam/depth/color/points:=/camera/depth/points
  vinerow sim --ros --scenario straight            # the simulated robot on the same topics

Every node except urdf first checks that the ROS master answers (ROS_MASTER_URI, or __master:=URI)
and says so in one line if it does not.  Ctrl-C stops the node (and everything 'up' started).

exit status: 0 stopped normally, 2 rospy missing, no ROS master, bad arguments."""

NODES = ("plane", "motion", "joy", "gamepad", "odom", "sim")


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("ros", help="run the ROS 1 nodes (plane, motion, joy, gamepad, odom, sim, up, urdf)",
                              description=DESCRIPTION, epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("node", nargs="?", choices=(*NODES, "urdf", "up"), help="what to run")
    p.add_argument("ros_args", nargs=argparse.REMAINDER,
                   help="ROS remappings and private parameters (a:=b, _threshold:=0.02); for 'up': node names")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.node is None:  # argparse would also call the REMAINDER "required"
        raise ConfigError(f"say what to run: one of {', '.join((*NODES, 'urdf', 'up'))} (see 'vinerow ros --help')")
    if args.node == "urdf":
        from vinerow.ros.urdf import robot_urdf

        sys.stdout.write(robot_urdf())
        return 0
    from vinerow.ros._node import import_rospy

    rospy = import_rospy()  # RosUnavailable (a VinerowError: one line, exit 2) when rospy is missing
    check_master(args.ros_args)
    if args.node == "up":
        from vinerow.ros.launch import bring_up

        return bring_up(args.ros_args or None)
    module = importlib.import_module(f"vinerow.ros.{args.node}_node")
    try:
        rc: int = module.main(args.ros_args)
    except rospy.exceptions.ROSException as exc:  # e.g. ROSInitException: the master went away
        raise RosUnavailable(f"ROS: {exc}") from None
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
