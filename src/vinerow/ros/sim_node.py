"""Software in the loop: the simulator as the robot, on the thesis's topics (``vinerow ros sim``).

The simulated world, camera, laser and robot of :mod:`vinerow.sim` stand in
for the real hardware, and the real nodes (plane, motion, joy, odom) run
unchanged against them:

* out: ``/LatCam/depth/color/points`` (PointCloud2, the simulated D435 at its
  rate, full frames), ``/m2wr/laser/scan`` (LaserScan, the thesis's Gazebo
  laser topic, B.1; frame ``base_link``), ``/robo_explorer/enc`` (String
  ``"stamp, RL, RR, FR, FL, count"`` at ``~enc_rate`` Hz), ``/joy`` (a scripted
  gamepad that does the handshake, both triggers then A, and switches auto
  mode on with RB, then rests; ``_joy:=false`` leaves ``/joy`` to a real pad)
  and ``/sim/ground_truth`` (nav_msgs/Odometry in the fixed frame ``map``, REP 105);
  The script starts once the control joy node subscribes to ``/joy``.
* in: ``/robo_explorer/cmd_vel`` (the control joy node's PWM in ``linear.x``
  and steering word W in ``angular.z``) and ``/robo_explorer/io_status`` (the
  I/O board outputs, which select the steering mode as on the real robot),
  turned back into a :class:`~vinerow.records.DriveCommand` for
  :class:`~vinerow.sim.robot.SimRobot`.

Time: the simulator steps at ``~physics_hz`` with a fixed ``dt`` and is paced
to ROS (wall) time with ``rospy.Rate``; every message is stamped with ROS time.
Parameters: ``~scenario`` (default), ``~seed`` 0, ``~world`` (a world JSON
file instead of the scenario's), ``~physics_hz`` 100, ``~enc_rate`` 20,
``~joy`` true, ``~laser`` true, ``~max_time`` 0 (s, 0 = until shutdown).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from vinerow.config import BASE_FRAME, CAMERA_FRAME, MAP_FRAME
from vinerow.records import DriveCommand, SteeringMode
from vinerow.ros._node import Throttle, init_node, param
from vinerow.ros.messages import cloud_from_points, joy_msg, odometry_msg
from vinerow.sim.schedule import MultiRateSchedule
from vinerow.vehicle.arbiter import ArbiterConfig
from vinerow.vehicle.kinematics import steer_limit_rad

if TYPE_CHECKING:
    from vinerow.sim.contact import SoilAt

from vinerow.ros.topics import CLOUD as TOPIC_CLOUD
from vinerow.ros.topics import ENCODERS as TOPIC_ENC
from vinerow.ros.topics import GROUND_TRUTH as TOPIC_TRUTH
from vinerow.ros.topics import IO_STATUS as TOPIC_IO
from vinerow.ros.topics import JOY as TOPIC_JOY
from vinerow.ros.topics import ROBOT_CMD_VEL as TOPIC_CMD
from vinerow.ros.topics import SCAN as TOPIC_SCAN

JOY_RATE_HZ = 20.0  # the scripted pad's message rate
REST_AXES = (0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0)  # sticks centred, triggers released (+1), D-pad centred


def scripted_joy(t_s: float) -> tuple[tuple[float, ...], tuple[int, ...]]:
    """The scripted pad at ``t_s`` s after start: handshake (triggers, then A), RB for auto mode, then rest."""
    axes = list(REST_AXES)
    buttons = [0] * 15
    if 0.5 <= t_s < 1.2:
        axes[4] = axes[5] = -1.0  # B.5 line 69: both triggers fully pressed
    elif 1.5 <= t_s < 2.0:
        buttons[0] = 1  # A (line 75)
    elif 2.5 <= t_s < 3.0:
        buttons[7] = 1  # RB: auto mode (line 130)
    return tuple(axes), tuple(buttons)


def mode_from_outputs(out_1: bool, out_2: bool, out_3: bool) -> SteeringMode:
    """The steering mode the I/O board's outputs select (inverse of ``vehicle.modes.mode_levels``)."""
    if out_2:
        return SteeringMode.CIRC
    if out_1:
        return SteeringMode.SIDE
    return SteeringMode.FOUR_WD if out_3 else SteeringMode.TWO_WD


def drive_from_robot_cmd(pwm: float, word: float, mode: SteeringMode, config: ArbiterConfig,
                         steer_limit: float) -> DriveCommand:
    """The DriveCommand of a ``/robo_explorer/cmd_vel`` (inverse of the arbiter's output mapping)."""
    speed = max(-1.0, min(1.0, pwm / config.max_pwm)) * config.max_speed_mps
    steer = max(-1.0, min(1.0, word)) * steer_limit if mode in (SteeringMode.TWO_WD, SteeringMode.FOUR_WD) else 0.0
    return DriveCommand(mode=mode, speed_mps=speed, steer_rad=steer)


class SimBridge:
    def __init__(self, rospy: Any) -> None:
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import Joy, LaserScan, PointCloud2
        from std_msgs.msg import String

        from vinerow.ros.messages import robo_io_class
        from vinerow.sim.camera import DepthCamera
        from vinerow.sim.lidar import Lidar
        from vinerow.sim.loop import LoopConfig
        from vinerow.sim.robot import SimRobot, SimRobotConfig
        from vinerow.sim.scenarios import get_scenario
        from vinerow.sim.world import World, load_world

        self.rospy = rospy
        scenario = get_scenario(param(rospy, "scenario", "default"))
        seed = param(rospy, "seed", 0)
        world_file = param(rospy, "world", "")
        self.world = load_world(world_file) if world_file else World.from_spec(scenario.world(seed))
        self.rng = np.random.default_rng([seed, 3])
        loop = LoopConfig(camera=scenario.camera)
        self.geometry = loop.geometry
        self.robot = SimRobot(SimRobotConfig(geometry=loop.geometry),
                              start=self.world.start_pose(along_m=scenario.start_along_m),
                              rng=np.random.default_rng([seed, 2]))
        self.camera = DepthCamera(loop.camera, loop.mount, crop=None)
        self.lidar = Lidar() if param(rospy, "laser", True) else None
        self.physics_hz = param(rospy, "physics_hz", 100.0)
        self.enc_hz = param(rospy, "enc_rate", 20.0)
        self.joy_enabled = param(rospy, "joy", True)
        self.max_time_s = param(rospy, "max_time", 0.0)
        self.arbiter_config = ArbiterConfig()
        self.steer_limit = steer_limit_rad(self.geometry)
        self.warn = Throttle(rospy.logwarn)
        self.cloud = np.empty((loop.camera.height_px, loop.camera.width_px, 3), dtype=np.float32)
        self.pwm = 0.0
        self.word = 0.0
        self.mode = SteeringMode.TWO_WD
        self.enc_count = 0
        self.cloud_pub = rospy.Publisher(TOPIC_CLOUD, PointCloud2, queue_size=1)
        self.scan_pub = rospy.Publisher(TOPIC_SCAN, LaserScan, queue_size=1)
        self.enc_pub = rospy.Publisher(TOPIC_ENC, String, queue_size=10)
        self.joy_pub = rospy.Publisher(TOPIC_JOY, Joy, queue_size=10) if self.joy_enabled else None
        self.truth_pub = rospy.Publisher(TOPIC_TRUTH, Odometry, queue_size=10)
        self.LaserScan, self.String = LaserScan, String
        rospy.Subscriber(TOPIC_CMD, Twist, self.on_cmd, queue_size=1)
        rospy.Subscriber(TOPIC_IO, robo_io_class(), self.on_io, queue_size=10)

    def on_cmd(self, msg: Any) -> None:
        pwm, word = float(msg.linear.x), float(msg.angular.z)
        if math.isfinite(pwm) and math.isfinite(word):
            self.pwm, self.word = pwm, word
        else:
            self.warn("cmd", "non-finite /robo_explorer/cmd_vel dropped")

    def on_io(self, msg: Any) -> None:
        self.mode = mode_from_outputs(bool(msg.out_1), bool(msg.out_2), bool(msg.out_3))

    def run(self) -> None:
        rospy = self.rospy
        dt = 1.0 / self.physics_hz
        rate = rospy.Rate(self.physics_hz)
        schedule = MultiRateSchedule(self.physics_hz, self.rates_hz())
        n = 0
        joy_t0: float | None = None
        soil_at = self.soil_lookup()
        while not rospy.is_shutdown():
            t = n * dt
            if self.max_time_s and t > self.max_time_s:
                break
            drive = drive_from_robot_cmd(self.pwm, self.word, self.mode, self.arbiter_config, self.steer_limit)
            state = self.robot.step(drive, dt, soil_at=soil_at)
            stamp = rospy.Time.now()
            pose = state.pose
            due = schedule.due(n)
            if "camera" in due:
                self.camera.render(self.world, pose, self.rng, full=True, out=self.cloud)
                self.cloud_pub.publish(cloud_from_points(self.cloud, stamp, CAMERA_FRAME))
            if "scan" in due and self.lidar is not None:
                self.publish_scan(stamp, self.lidar.scan(self.world, pose, self.rng))
            if "encoders" in due:
                self.enc_count += 1
                rl, rr, fr, fl = state.encoder_ticks
                self.enc_pub.publish(self.String(data=f"{t:.6f}, {rl}, {rr}, {fr}, {fl}, {self.enc_count}"))
                self.truth_pub.publish(odometry_msg(stamp, pose.x_m, pose.y_m, pose.yaw_rad, state.vx_mps,
                                                    state.vy_mps, state.wz_radps, MAP_FRAME, BASE_FRAME))
            if "joy" in due and self.joy_pub is not None:
                if joy_t0 is None and self.joy_pub.get_num_connections() > 0:
                    joy_t0 = t  # the script starts once the control joy node listens
                axes, buttons = scripted_joy(t - joy_t0) if joy_t0 is not None else (REST_AXES, (0,) * 15)
                self.joy_pub.publish(joy_msg(stamp, axes, buttons))
            n += 1
            rate.sleep()

    def rates_hz(self) -> dict[str, float]:
        """The rates of what the bridge publishes: camera, laser (if on), encoders and ground truth, joy (if on)."""
        rates = {"camera": self.camera.config.rate_hz}
        if self.lidar is not None:
            rates["scan"] = self.lidar.config.rate_hz
        rates["encoders"] = self.enc_hz
        if self.joy_pub is not None:
            rates["joy"] = JOY_RATE_HZ
        return rates

    def soil_lookup(self) -> SoilAt | None:
        from vinerow.sim.loop import soil_lookup

        return soil_lookup(self.world)

    def publish_scan(self, stamp: Any, ranges: Any) -> None:
        assert self.lidar is not None
        c = self.lidar.config
        scan = self.LaserScan()
        scan.header.stamp, scan.header.frame_id = stamp, BASE_FRAME
        scan.angle_min, scan.angle_max = c.angle_min_rad, c.angle_max_rad
        scan.angle_increment = (c.angle_max_rad - c.angle_min_rad) / max(c.beams - 1, 1)
        scan.range_min, scan.range_max = c.range_min_m, c.range_max_m
        scan.scan_time = 1.0 / c.rate_hz
        scan.ranges = [float(r) for r in np.asarray(ranges, dtype=np.float64)]
        self.scan_pub.publish(scan)


def main(argv: Sequence[str] | None = None) -> int:
    rospy = init_node("vinerow_sim", argv)
    bridge = SimBridge(rospy)
    with contextlib.suppress(rospy.ROSInterruptException):
        bridge.run()
    return 0
