"""Control-joy node (thesis Appendix B.5, ``control_joy``), through :class:`vinerow.vehicle.arbiter.Arbiter`.

Subscribes ``/joy`` (sensor_msgs/Joy) and ``/cmd_vel`` (the motion node's
Twist).  A 10 Hz timer (B.5 line 172, ``ArbiterConfig.rate_hz``) hands the
newest message of each (or None) to :meth:`Arbiter.step` and publishes

* ``/robo_explorer/cmd_vel`` (Twist, every tick: ``linear.x`` the PWM,
  ``angular.z`` the steering word W, as B.5);
* ``/robo_explorer/io_status`` (robo_explorer/robo_io, on change; latched);
* ``/robo_explorer/state`` (std_msgs/String "2wd"/"4wd"/"side"/"circ", on
  change; latched);
* ``~status`` (std_msgs/String, JSON: armed, auto, state, record, watchdog, reason; on change).

Two safety rules live here, in the node that publishes the robot's command:

* watchdog: in auto mode, when no motion command has arrived for
  ``~cmd_timeout`` s (0.4 s, checked every 0.1 s tick: a zero is out at most
  0.5 s after the last command), the node publishes a zero command until
  commands come again (the motion node died or hangs; the arbiter's own dead
  man would only start ramping down after 0.5 s);
* shutdown: on SIGINT/SIGTERM (rospy's shutdown) the tick timer stops and a
  zero command is published last, before the publisher closes.

The record toggle (B) starts and stops a real ``rosbag record`` of
``~record_topics`` into ``~record_dir`` (:class:`vinerow.ros.recorder.BagRecorder`:
lz4 chunks, split at ``~record_split_mb``, stopped at ``~record_max_mb``) and
the decimated camera cloud it records (``~record_cloud_every``,
``~record_cloud_stride``); the light output is on while it records.  Malformed Joy/Twist messages are
logged and dropped.
"""

from __future__ import annotations

import json
import os
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from vinerow.checks import check_positive
from vinerow.errors import VinerowError
from vinerow.records import STOP_COMMAND, VelocityCommand
from vinerow.ros._node import RosNode, param, spin
from vinerow.ros.messages import command_from_twist, joy_fields, robo_io_class, robo_io_from_status, twist_from_command
from vinerow.ros.recorder import DEFAULT_TOPICS, BagRecorder, CloudDecimator
from vinerow.ros.topics import CLOUD as TOPIC_CLOUD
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
        self.cmd_timeout_s = check_positive(param(rospy, "cmd_timeout", 0.4), "~cmd_timeout")
        self.last_cmd_s = -float("inf")
        self.watchdog = False
        self.lock = threading.Lock()  # one publisher of the robot command at a time; none after shutdown
        self.stopped = False
        self.recorder, self.decimator = make_recorder(rospy, self.warn)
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
        rospy.on_shutdown(self.on_shutdown)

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
            return
        self.last_cmd_s = self.rospy.get_time()

    def on_shutdown(self) -> None:
        """Stop ticking, publish a zero command last (and give the sender threads time to send it), stop recording."""
        with self.lock:
            self.stopped = True
            self.cmd_pub.publish(twist_from_command(STOP_COMMAND))
        time.sleep(0.2)  # rospy publishes from per-connection threads that close with the node
        self.recorder.stop()

    def on_tick(self, _event: Any) -> None:
        with self.lock:
            if not self.stopped:
                self.tick()

    def tick(self) -> None:
        joy, cmd = self.pending_joy, self.pending_cmd
        self.pending_joy = self.pending_cmd = None
        try:
            now = self.rospy.get_time()
            out = self.arbiter.step(now, joy, cmd)
        except VinerowError as exc:
            self.warn("step", f"arbiter tick skipped: {exc}")
            return
        silent = out.auto and now - self.last_cmd_s > self.cmd_timeout_s
        if silent and not self.watchdog:
            self.rospy.logwarn(f"watchdog: no motion command on {TOPIC_PLANNER} for {self.cmd_timeout_s} s in auto "
                               "mode, commanding zero")
        self.watchdog = silent
        self.cmd_pub.publish(twist_from_command(STOP_COMMAND if silent else out.cmd_vel))
        io = robo_io_from_status(out.io)
        levels = (io.out_0, io.out_1, io.out_2, io.out_3)
        if levels != self.last_io:
            self.io_pub.publish(io)
            self.last_io = levels
        if out.state != self.last_state:
            self.state_pub.publish(self.String(data=out.state))
            self.last_state = out.state
        try:
            self.decimator.set(out.io.record)
            note = self.recorder.set(out.io.record)
        except VinerowError as exc:
            self.warn("record", f"cannot record: {exc}")
        else:
            if note is not None:
                self.rospy.logwarn(note)
        status = json.dumps({"armed": out.armed, "auto": out.auto, "state": out.state, "record": out.io.record,
                             "recording": self.recorder.recording, "light": io.out_0, "watchdog": self.watchdog,
                             "reason": out.reason})
        if status != self.last_status:
            self.status_pub.publish(self.String(data=status))
            self.last_status = status


def make_recorder(rospy: Any, warn: Any) -> tuple[BagRecorder, CloudDecimator]:
    """The record toggle's recorder and cloud decimator from the node's ``~record_*`` parameters."""
    ros_home = Path(os.environ.get("ROS_HOME", Path.home() / ".ros"))
    recorder = BagRecorder(
        param(rospy, "record_dir", "") or str(ros_home / "bags"),
        param(rospy, "record_topics", list(DEFAULT_TOPICS)),
        log=ros_home / "vinerow_record.log",
        max_mb=param(rospy, "record_max_mb", 1024.0),
        split_mb=param(rospy, "record_split_mb", 256.0),
        compression=param(rospy, "record_compression", "lz4"),
    )
    decimator = CloudDecimator(rospy, TOPIC_CLOUD, every=param(rospy, "record_cloud_every", 3),
                               stride=param(rospy, "record_cloud_stride", 2), warn=warn)
    return recorder, decimator


def main(argv: Sequence[str] | None = None) -> int:
    return spin("control_joy", JoyNode, argv)
