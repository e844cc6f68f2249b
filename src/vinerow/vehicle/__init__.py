"""vinerow.vehicle: the four-wheel-steer robot's vehicle layer: the arbiter between gamepad and
planner, steering-mode machine (2wd, 4wd, side, circ), speed ramps, teleoperation decoding and the
kinematics of each mode.

Pure and time-free: every step takes the time and returns the drive command.
Lazy imports.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vinerow import lazy_exports

if TYPE_CHECKING:
    from vinerow.vehicle.arbiter import Arbiter, ArbiterConfig, ArbiterOutput
    from vinerow.vehicle.kinematics import body_twist, turn_radius_m, wheel_angles, wheel_commands
    from vinerow.vehicle.modes import IoStatus, ModeConfig, ModeMachine
    from vinerow.vehicle.ramps import RampConfig, ramp_toward, secure_vel_shutdown
    from vinerow.vehicle.teleop import Handshake, JoyMapping, JoyState, TeleopInput, decode

_EXPORTS = {
    "Arbiter": "vinerow.vehicle.arbiter",
    "ArbiterConfig": "vinerow.vehicle.arbiter",
    "ArbiterOutput": "vinerow.vehicle.arbiter",
    "IoStatus": "vinerow.vehicle.modes",
    "ModeConfig": "vinerow.vehicle.modes",
    "ModeMachine": "vinerow.vehicle.modes",
    "RampConfig": "vinerow.vehicle.ramps",
    "ramp_toward": "vinerow.vehicle.ramps",
    "secure_vel_shutdown": "vinerow.vehicle.ramps",
    "Handshake": "vinerow.vehicle.teleop",
    "JoyMapping": "vinerow.vehicle.teleop",
    "JoyState": "vinerow.vehicle.teleop",
    "TeleopInput": "vinerow.vehicle.teleop",
    "decode": "vinerow.vehicle.teleop",
    "body_twist": "vinerow.vehicle.kinematics",
    "turn_radius_m": "vinerow.vehicle.kinematics",
    "wheel_angles": "vinerow.vehicle.kinematics",
    "wheel_commands": "vinerow.vehicle.kinematics",
}
__all__ = [
    "Arbiter",
    "ArbiterConfig",
    "ArbiterOutput",
    "Handshake",
    "IoStatus",
    "JoyMapping",
    "JoyState",
    "ModeConfig",
    "ModeMachine",
    "RampConfig",
    "TeleopInput",
    "body_twist",
    "decode",
    "ramp_toward",
    "secure_vel_shutdown",
    "turn_radius_m",
    "wheel_angles",
    "wheel_commands",
]
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
