"""Odometry node (thesis Appendix B.6, ``odom_publisher``), through :class:`vinerow.estimation.odometry.WheelOdometry`.

Subscribes ``/robo_explorer/enc`` (std_msgs/String ``"stamp, RL, RR, FR, FL,
count"``, B.6 line 22), ``/robo_explorer/state`` (the steering mode) and
``/robo_explorer/cmd_vel`` (its ``angular.z`` is the steering word W, B.6
line 155).  Each encoder string becomes an
:class:`~vinerow.estimation.odometry.EncoderReading` with the mode and W in
force; every new estimate is published as nav_msgs/Odometry on
``/robo_explorer/odom`` and as the tf ``odom -> base_link``.  A garbled
encoder string (or an unknown state) is logged and dropped.

Stamps: dt comes from the encoder stamps (the robot's clock); the published
header stamp is ROS time at reception (as B.6 line 132), unless
``~use_encoder_stamp`` is true.  Parameters: :data:`ODOM_PARAMS` (checked at start).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from vinerow.config import BASE_FRAME, ODOM_FRAME
from vinerow.errors import VinerowError
from vinerow.estimation.odometry import EncoderReading, WheelOdometry
from vinerow.records import SteeringMode
from vinerow.ros._node import Param, RosNode, as_bool, as_str, read_params, spin
from vinerow.ros.messages import (
    command_from_twist,
    odometry_msg,
    parse_enc_string,
    s_to_stamp,
    transform_msg,
    yaw_quaternion,
)
from vinerow.ros.topics import ENCODERS as TOPIC_ENC
from vinerow.ros.topics import ODOM as TOPIC_ODOM
from vinerow.ros.topics import ROBOT_CMD_VEL as TOPIC_CMD
from vinerow.ros.topics import STATE as TOPIC_STATE

ODOM_PARAMS = (
    Param("odom_frame", ODOM_FRAME, as_str, "the odometry frame (REP 105)"),
    Param("base_frame", BASE_FRAME, as_str, "the robot frame"),
    Param("use_encoder_stamp", False, as_bool, "stamp with the encoder's clock instead of ROS time"),
    Param("publish_tf", True, as_bool, "broadcast the tf odom -> base_link"),
)


class OdomNode(RosNode):
    def __init__(self, rospy: Any) -> None:
        import tf2_ros
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from std_msgs.msg import String

        super().__init__(rospy)
        p = read_params(rospy, ODOM_PARAMS)
        self.odom_frame, self.base_frame = p["odom_frame"], p["base_frame"]
        self.use_encoder_stamp, self.publish_tf = p["use_encoder_stamp"], p["publish_tf"]
        self.odometry = WheelOdometry()
        self.mode = SteeringMode.TWO_WD  # B.6 line 13: state = "2wd"
        self.steer = 0.0  # B.6: W
        self.odom_pub = rospy.Publisher(TOPIC_ODOM, Odometry, queue_size=10)
        self.tf = tf2_ros.TransformBroadcaster()
        rospy.Subscriber(TOPIC_STATE, String, self.on_state, queue_size=10)
        rospy.Subscriber(TOPIC_CMD, Twist, self.on_cmd, queue_size=10)
        rospy.Subscriber(TOPIC_ENC, String, self.on_enc, queue_size=100)

    def on_state(self, msg: Any) -> None:
        try:
            self.mode = SteeringMode.parse(msg.data)
        except VinerowError as exc:
            self.warn("state", f"state message dropped: {exc}")

    def on_cmd(self, msg: Any) -> None:
        try:
            self.steer = max(-1.0, min(1.0, command_from_twist(msg).wz_radps))
        except VinerowError as exc:
            self.warn("cmd", f"cmd_vel message dropped: {exc}")

    def on_enc(self, msg: Any) -> None:
        try:
            stamp_s, ticks, _count = parse_enc_string(msg.data)
        except VinerowError as exc:
            self.odometry.skip(str(exc))
            self.warn("enc", f"encoder message dropped: {exc}")
            return
        est = self.odometry.update(EncoderReading(stamp_s, ticks, self.mode, self.steer))
        if est is None:
            if self.odometry.warnings and self.odometry.skipped:
                self.warn("odom", f"encoder reading not used: {self.odometry.warnings[-1]}")
            return
        stamp = s_to_stamp(stamp_s) if self.use_encoder_stamp else self.rospy.Time.now()
        p = est.pose
        self.odom_pub.publish(odometry_msg(stamp, p.x_m, p.y_m, p.yaw_rad, est.vx_mps, est.vy_mps, est.wz_radps,
                                           self.odom_frame, self.base_frame))
        if self.publish_tf:
            self.tf.sendTransform(transform_msg(stamp, self.odom_frame, self.base_frame, (p.x_m, p.y_m, 0.0),
                                                yaw_quaternion(p.yaw_rad)))


def main(argv: Sequence[str] | None = None) -> int:
    return spin("odom_publisher", OdomNode, argv)
