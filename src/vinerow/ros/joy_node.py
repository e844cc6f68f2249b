"""Control-joy node (thesis Appendix B.5, ``control_joy``), through :class:`vinerow.vehicle.arbiter.Arbiter`.

Subscribes ``/joy`` (sensor_msgs/Joy) and ``/cmd_vel`` (the motion node's
Twist).  A 10 Hz timer (B.5 line 172, ``ArbiterConfig.rate_hz``) hands the
newest message of each (or None) to :meth:`Arbiter.step` and publishes

* ``/robo_explorer/cmd_vel`` (Twist, every tick: ``linear.x`` the PWM,
  ``angular.z`` the steering word W, as B.5);
* ``/robo_explorer/io_status`` (robo_explorer/robo_io, on change; latched);
* ``/robo_explorer/state`` (std_msgs/String "2wd"/"4wd"/"side"/"circ", on
  change; latched);
* ``~status`` (std_msgs/String, JSON: armed, auto, state, record, reason; on change).

The record toggle (B) starts and stops a real ``rosbag record`` of
``~record_topics`` into ``~record_dir`` (:class:`vinerow.ros.recorder.BagRecorder`);
the light output is on while it records.  Malformed Joy/Twist messages are
logged and dropped.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from vinerow.errors import VinerowError
from vinerow.records import VelocityCommand
from vinerow.ros._node import RosNode, param, spin
from vinerow.ros.messages import command_from_twist, joy_fields, robo_io_class, robo_io_from_status, twist_from_command
from vinerow.ros.recorder import DEFAULT_TOPICS, BagRecorder
from vinerow.ros.topics import IO_STATUS as TOPIC_IO
from vinerow.ros.topics import JOY as TOPIC_JOY
from vinerow.ros.topics import PLANNER_CMD_VEL_GLOBAL as TOPIC_PLANNER
from vinerow.ros.topics import ROBOT_CMD_VEL as TOPIC_CMD
from vinerow.ros.topics import STATE as TOPIC_STATE
from vinerow.vehicle.arbiter import Arbiter, ArbiterConfig
from vinerow.vehicle.teleop import JoyState


class JoyNode(RosNode):
    def __init__(self, rospy: Any) -> None:
        from geometry_msgs.msg import Twist
        from sensor_msgs.msg import Joy
        from std_msgs.msg import String

        super().__init__(rospy)
        self.config = ArbiterConfig()
        self.arbiter = Arbiter(self.config)
        self.pending_joy: JoyState | None = None
        self.pending_cmd: VelocityCommand | None = None
        ros_home = Path(os.environ.get("ROS_HOME", Path.home() / ".ros"))
        self.recorder = BagRecorder(
            param(rospy, "record_dir", str(ros_home / "bags")),
            param(rospy, "record_topics", list(DEFAULT_TOPICS)),
            log=ros_home / "vinerow_record.log",
        )
        self.cmd_pub = rospy.Publisher(TOPIC_CMD, Twist, queue_size=10)
        self.io_pub = rospy.Publisher(TOPIC_IO, robo_io_class(), queue_size=10, latch=True)
        self.state_pub = rospy.Publisher(TOPIC_STATE, String, queue_size=10, latch=True)
        self.status_pub = rospy.Publisher("~status", String, queue_size=10, latch=True)
        self.String = String
        self.last_io: tuple[bool, ...] | None = None
        self.last_state: str | None = None
        self.last_status: str | None = None
        rospy.Subscriber(TOPIC_JOY, Joy, self.on_joy, queue_size=10)
        rospy.Subscriber(TOPIC_PLANNER, Twist, self.on_cmd, queue_size=1)
        self.timer = rospy.Timer(rospy.Duration(1.0 / self.config.rate_hz), self.on_tick)
        rospy.on_shutdown(self.recorder.stop)

    def on_joy(self, msg: Any) -> None:
        try:
            stamp_s, axes, buttons = joy_fields(msg)
        except VinerowError as exc:
            self.warn("joy", f"Joy message dropped: {exc}")
            return
        self.pending_joy = JoyState(stamp_s, axes, buttons)

    def on_cmd(self, msg: Any) -> None:
        try:
            self.pending_cmd = command_from_twist(msg)
        except VinerowError as exc:
            self.warn("cmd", f"cmd_vel message dropped: {exc}")

    def on_tick(self, _event: Any) -> None:
        joy, cmd = self.pending_joy, self.pending_cmd
        self.pending_joy = self.pending_cmd = None
        try:
            out = self.arbiter.step(self.rospy.get_time(), joy, cmd)
        except VinerowError as exc:
            self.warn("step", f"arbiter tick skipped: {exc}")
            return
        self.cmd_pub.publish(twist_from_command(out.cmd_vel))
        io = robo_io_from_status(out.io)
        levels = (io.out_0, io.out_1, io.out_2, io.out_3)
        if levels != self.last_io:
            self.io_pub.publish(io)
            self.last_io = levels
        if out.state != self.last_state:
            self.state_pub.publish(self.String(data=out.state))
            self.last_state = out.state
        try:
            self.recorder.set(out.io.record)
        except VinerowError as exc:
            self.warn("record", f"cannot record: {exc}")
        status = json.dumps({"armed": out.armed, "auto": out.auto, "state": out.state, "record": out.io.record,
                             "recording": self.recorder.recording, "light": io.out_0, "reason": out.reason})
        if status != self.last_status:
            self.status_pub.publish(self.String(data=status))
            self.last_status = status


def main(argv: Sequence[str] | None = None) -> int:
    return spin("control_joy", JoyNode, argv)
