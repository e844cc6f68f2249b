"""vinerow.ros: the ROS 1 edge: thin nodes (plane, motion, odometry, joystick, gamepad, simulator bridge)
around the objects the simulator tests, the shipped messages (``msg/Wall.msg``, ``msg/robo_io.msg``), the
URDF and the launch description.

Only this package imports rospy, and only when a node starts; the message
converters exported here are pure functions of their messages.  Lazy imports.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vinerow import lazy_exports

if TYPE_CHECKING:
    from vinerow.ros.messages import (
        cloud_from_points,
        command_from_twist,
        plane_from_wall_msg,
        points_from_cloud,
        twist_from_command,
        wall_class,
        wall_msg_from_plane,
    )

_EXPORTS = {
    "cloud_from_points": "vinerow.ros.messages",
    "command_from_twist": "vinerow.ros.messages",
    "plane_from_wall_msg": "vinerow.ros.messages",
    "points_from_cloud": "vinerow.ros.messages",
    "twist_from_command": "vinerow.ros.messages",
    "wall_class": "vinerow.ros.messages",
    "wall_msg_from_plane": "vinerow.ros.messages",
}
__all__ = [
    "cloud_from_points", "command_from_twist", "plane_from_wall_msg", "points_from_cloud", "twist_from_command",
    "wall_class", "wall_msg_from_plane",
]
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
