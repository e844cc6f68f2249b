"""``vinerow teleop --sim [--device PATH]``: drive the simulated thesis robot with a real gamepad."""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from typing import TextIO

from vinerow.cli._args import add_command
from vinerow.cli._common import positive_float
from vinerow.errors import ConfigError
from vinerow.sim.robot import SimRobot
from vinerow.vehicle.arbiter import Arbiter, ArbiterConfig, ArbiterOutput
from vinerow.vehicle.teleop import Gamepad, JoyMapping

DESCRIPTION = """\
Drive the simulated thesis robot (vinerow.sim.robot.SimRobot) with a gamepad, through the same
control-joy arbiter as the real robot (thesis Appendix B.5):

  1. press both triggers fully, then A (the safety handshake);
  2. left trigger forward, right trigger backward; right stick steers (2wd, 30 deg);
     left stick: 4wd; D-pad left/right: side mode; hold the right-stick button: spin (circ);
  3. a mode change stops the robot and waits for the wheels (about 6-7 s);
  4. RB toggles auto mode (no planner runs here, so the robot stops), B recording, Y the light.

The pose is printed a few times a second; Ctrl-C ends.  Needs the `evdev` package
(pip install 'vinerow[gamepad]') and read access to /dev/input/event*."""

EPILOG = """\
examples:
  vinerow teleop                                        # the simulator, the first gamepad under /dev/input
  vinerow teleop --sim --device /dev/input/event5 --usb
  vinerow teleop --sim --duration 60 --print-hz 5

Status line: t, pose (x, y, yaw), steering mode, speed, steering angle, flags [A auto, R recording,
L light, T wheels turning] and the arbiter's state (armed or not, and why).

exit status: 0 ended (Ctrl-C or --duration), 2 --device without --sim, no gamepad, evdev missing, bad arguments."""


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(subparsers, "teleop", "drive the simulated robot with a gamepad", DESCRIPTION, EPILOG)
    parser.add_argument("--sim", action="store_true",
                        help="drive the simulated robot (the only target so far; the default without --device)")
    parser.add_argument("--device", metavar="PATH", help="evdev device, e.g. /dev/input/event5 (default: first pad)")
    parser.add_argument("--usb", action="store_true", help="xpad (USB) axis layout instead of the Bluetooth one")
    parser.add_argument("--estop-button", type=int, default=3, metavar="N",
                        help="button index that e-stops (default 3 = X; -1 for none)")
    parser.add_argument("--duration", type=positive_float, metavar="S", help="stop after S seconds")
    parser.add_argument("--print-hz", type=positive_float, default=2.0, metavar="HZ", help="pose print rate")
    parser.set_defaults(func=run)


def format_status(out: ArbiterOutput, robot: SimRobot) -> str:
    s = robot.state
    p = s.pose
    flags = "".join(
        (
            "A" if out.auto else "-",
            "R" if out.io.record else "-",
            "L" if out.io.light else "-",
            "T" if s.transitioning else "-",
        )
    )
    return (
        f"t={s.stamp_s:7.1f}s  x={p.x_m:7.2f} y={p.y_m:7.2f} yaw={math.degrees(p.yaw_rad):7.1f}deg  "
        f"{s.mode.value:>4} v={s.speed_mps:+.2f} steer={math.degrees(s.steer_rad):+5.1f}deg  "
        f"[{flags}] {'armed' if out.armed else 'NOT ARMED'}: {out.reason}"
    )


def teleop_loop(
    pad: Gamepad,
    arbiter: Arbiter,
    robot: SimRobot,
    *,
    clock: Callable[[], float],
    sleep: Callable[[float], None],
    duration_s: float | None = None,
    print_hz: float = 2.0,
    out: TextIO = sys.stdout,
    substeps: int = 5,
) -> int:
    """Run the arbiter at its rate on pad input and step the robot in real time; returns ticks run."""
    period = 1.0 / arbiter.config.rate_hz
    start = clock()
    next_tick = start
    next_print = start
    ticks = 0
    while duration_s is None or clock() - start < duration_s:
        now = clock() - start
        result = arbiter.step(now, joy=pad.read(now), wheels_mode=robot.state.settled_mode)
        for _ in range(substeps):
            robot.step(result.drive, period / substeps)
        ticks += 1
        if clock() >= next_print:
            print(format_status(result, robot), file=out, flush=True)
            next_print += 1.0 / print_hz
        next_tick += period
        delay = next_tick - clock()
        if delay > 0:
            sleep(delay)
        else:
            next_tick = clock()  # fell behind: do not try to catch up with a burst of ticks
    return ticks


def run(args: argparse.Namespace) -> int:
    if not args.sim and args.device is not None:  # no --device names no robot either: the simulator it is
        raise ConfigError("--device without --sim: teleop drives only the simulator (add --sim); on the robot, "
                          "run the ROS control node (vinerow ros)")
    from vinerow.io.gamepad import XPAD_USB_LAYOUT, EvdevLayout, open_gamepad

    layout = XPAD_USB_LAYOUT if args.usb else EvdevLayout()
    estop = None if args.estop_button is None or args.estop_button < 0 else args.estop_button
    pad = open_gamepad(args.device, layout)
    print(f"vinerow teleop: gamepad {pad.path}; press both triggers fully, then A", file=sys.stderr)
    arbiter = Arbiter(ArbiterConfig(mapping=JoyMapping(estop_button=estop)))
    robot = SimRobot()
    try:
        teleop_loop(
            pad, arbiter, robot, clock=time.monotonic, sleep=time.sleep,
            duration_s=args.duration, print_hz=args.print_hz,
        )
    except KeyboardInterrupt:  # Ctrl-C is the normal way to end teleop
        print("vinerow teleop: stopped", file=sys.stderr)
    finally:
        pad.close()
    return 0
