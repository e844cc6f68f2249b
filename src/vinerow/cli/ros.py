"""``vinerow ros``: start the ROS 1 nodes (Debian's rospy), print the URDF, or bring the whole pipeline up."""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Any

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

NODES = ("plane", "motion", "joy", "gamepad", "odom", "sim")


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("ros", help="run the ROS 1 nodes (plane, motion, joy, gamepad, odom, sim, up, urdf)",
                              description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("node", choices=(*NODES, "urdf", "up"), help="what to run")
    p.add_argument("ros_args", nargs=argparse.REMAINDER,
                   help="ROS remappings and private parameters (a:=b, _threshold:=0.02); for 'up': node names")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.node == "urdf":
        from vinerow.ros.urdf import robot_urdf

        sys.stdout.write(robot_urdf())
        return 0
    from vinerow.ros._node import import_rospy

    import_rospy()  # RosUnavailable (a VinerowError: one line, exit 2) when rospy is missing
    if args.node == "up":
        from vinerow.ros.launch import bring_up

        return bring_up(args.ros_args or None)
    module = importlib.import_module(f"vinerow.ros.{args.node}_node")
    rc: int = module.main(args.ros_args)
    return rc


def run_sim_bridge(args: argparse.Namespace) -> int:
    """``vinerow sim --ros``: the simulator bridge with the scenario, seed, world and time of ``vinerow sim``."""
    from vinerow.ros._node import import_rospy

    import_rospy()
    from vinerow.ros.sim_node import main as sim_main

    ros_args = [f"_scenario:={args.scenario}", f"_seed:={args.seed}"]
    if getattr(args, "world", None) is not None:
        ros_args.append(f"_world:={args.world}")
    if getattr(args, "max_time", None) is not None:
        ros_args.append(f"_max_time:={float(args.max_time)}")
    return sim_main(ros_args)
