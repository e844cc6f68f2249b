"""Gamepad node: a Linux input device (evdev) -> sensor_msgs/Joy on ``/joy``.

Debian has no ROS ``joy`` package, so vinerow ships this replacement for
``joy_node`` built on :mod:`vinerow.io.gamepad` (same normalisation and, by
default, the thesis's Xbox One index layout).  A timer polls the pad at
``~rate`` Hz (default 50) and publishes when the state changes, and at
least every ``1 / ~autorepeat_rate`` s (default 20 Hz, so that the control
joy node's dead man does not fire while a stick is held still; ROS
``joy_node``'s option of the same name).  If the pad is missing or lost,
the node says so (throttled), publishes nothing (the dead man then stops the
robot) and tries to reopen it every second.

Parameters (:data:`GAMEPAD_PARAMS`, checked at start): ``~device`` (e.g.
``/dev/input/event5``; default: the first gamepad found), ``~layout``
("bluetooth" default, or "xpad" for the USB driver's axis names), ``~rate``,
``~autorepeat_rate``, ``~frame_id``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from vinerow.errors import VinerowError
from vinerow.io.gamepad import XPAD_USB_LAYOUT, EvdevLayout, open_gamepad
from vinerow.ros._node import Param, Throttle, as_choice, as_positive, as_str, read_params, spin
from vinerow.ros.messages import joy_msg
from vinerow.ros.topics import JOY as TOPIC_JOY
from vinerow.vehicle.teleop import Gamepad

LAYOUTS = {"bluetooth": EvdevLayout(), "xpad": XPAD_USB_LAYOUT}
GAMEPAD_PARAMS = (
    Param("device", "", as_str, "evdev device path; empty: the first gamepad found"),
    Param("layout", "bluetooth", as_choice(tuple(LAYOUTS)), "axis and button layout"),
    Param("rate", 50.0, as_positive, "Hz the pad is polled at"),
    Param("autorepeat_rate", 20.0, as_positive, "Hz the state is repeated at while it does not change"),
    Param("frame_id", "", as_str, "frame id of the Joy messages"),
)


class GamepadNode:
    def __init__(self, rospy: Any, pad: Gamepad | None = None) -> None:
        from sensor_msgs.msg import Joy

        self.rospy = rospy
        p = read_params(rospy, GAMEPAD_PARAMS)
        self.device = p["device"] or None
        self.layout = LAYOUTS[p["layout"]]
        self.frame_id = p["frame_id"]
        rate = p["rate"]
        self.repeat_s = 1.0 / p["autorepeat_rate"]
        self.warn = Throttle(rospy.logerr, period_s=5.0)
        self.pad = pad
        self.last: tuple[tuple[float, ...], tuple[int, ...]] | None = None
        self.last_pub_s = -1e18
        self.next_open_s = 0.0
        self.pub = rospy.Publisher(TOPIC_JOY, Joy, queue_size=10)
        self.timer = rospy.Timer(rospy.Duration(1.0 / rate), self.on_timer)
        rospy.on_shutdown(self.close)

    def close(self) -> None:
        if self.pad is not None:
            self.pad.close()

    def on_timer(self, _event: Any) -> None:
        now_s = self.rospy.get_time()
        if self.pad is None:
            if now_s < self.next_open_s:
                return
            self.next_open_s = now_s + 1.0
            try:
                self.pad = open_gamepad(self.device, self.layout)
            except VinerowError as exc:
                self.warn("open", f"no gamepad: {exc}")
                return
            self.rospy.loginfo(f"gamepad opened: {getattr(self.pad, 'path', self.device)}")
        try:
            state = self.pad.read(now_s)
        except VinerowError as exc:
            self.warn("read", f"gamepad lost: {exc}")
            self.close()
            self.pad = None
            return
        if state is None:
            return
        key = (state.axes, state.buttons)
        if key != self.last or now_s - self.last_pub_s >= self.repeat_s:
            self.pub.publish(joy_msg(self.rospy.Time.now(), state.axes, state.buttons, self.frame_id))
            self.last, self.last_pub_s = key, now_s


def main(argv: Sequence[str] | None = None) -> int:
    return spin("gamepad", GamepadNode, argv)
