"""Every ROS topic vinerow uses, defined once, with the thesis listing that names it.

The nodes import these under their own short names (``TOPIC_CMD`` ...); a topic
shared by several nodes (the wheel command, the encoders, the joystick) is
spelled in one place only.
"""

from __future__ import annotations

CLOUD = "/LatCam/depth/color/points"  # B.3 line 47: the D435's organized cloud
WALL = "/wallinfo/LatCam_frame"  # B.3 line 43, B.4 line 187: the fitted plane (vinerow/Wall)
CROPPED = "/wallinfo/pc"  # B.3 line 45: the cropped cloud
PLANNER_CMD_VEL = "cmd_vel"  # B.4 line 175: the motion controller's command (resolves to /cmd_vel)
PLANNER_CMD_VEL_GLOBAL = "/cmd_vel"  # B.5 line 173: what control joy listens to
WALL_POINT = "wallinfo/base_frame/point"  # B.4 line 176
WALL_POLYGON = "wallinfo/base_frame/polygon"  # B.4 line 177
JOY = "/joy"  # B.5 line 171
ROBOT_CMD_VEL = "/robo_explorer/cmd_vel"  # B.5 line 168, B.6 line 176: the wheel command to the robot
IO_STATUS = "/robo_explorer/io_status"  # B.5 line 169
STATE = "/robo_explorer/state"  # B.5 line 170, B.6 line 177: the steering mode
ENCODERS = "/robo_explorer/enc"  # B.6 line 178
ODOM = "/robo_explorer/odom"  # B.6 line 175
SCAN = "/m2wr/laser/scan"  # B.1: the simulated 2D laser
RECORD_CLOUD = "/vinerow/record/points"  # vinerow: the decimated cloud the record toggle stores (ros/recorder.py)
GROUND_TRUTH = "/sim/ground_truth"  # the simulator's true pose (map frame), never used by the robot's nodes
DIAGNOSTICS = "/diagnostics"  # diagnostic_msgs/DiagnosticArray of every vinerow node (ROS's standard topic)
MARKERS = "wallinfo/base_frame/markers"  # visualization_msgs/MarkerArray: the wall plane and the desired line
