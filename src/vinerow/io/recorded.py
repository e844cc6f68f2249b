"""What the robot itself decided while a bag was recorded, and how a replay compares with it.

A bag recorded on the robot (``vinerow ros up`` and ``rosbag record``) can hold,
next to the clouds, the motion node's own output:

* its decisions: ``/motion_control/decision`` (``std_msgs/String`` holding JSON:
  ``stamp`` (the wall's header stamp, which is the cloud's), ``decision`` (the
  thesis action name), ``vx``, ``vy``, ``wz`` and the raw and filtered
  distances; ``vinerow.ros.motion_node``);
* its velocity command: ``/cmd_vel`` (``geometry_msgs/Twist``, B.4 line 175;
  ``vinerow.ros.topics.PLANNER_CMD_VEL_GLOBAL``).

:func:`read_recording` reads both (either may be missing), :func:`compare_decisions`
and :func:`compare_commands` pair them with the replayed frames, and
:meth:`Recording.first_estimate` is the robot's first recorded filter state,
from which a replay can start (``vinerow replay --initial-state bag``).

The topic names are spelled here and not imported from :mod:`vinerow.ros.topics`:
``io`` sits below ``ros`` in the layers and must not import it.  The bag reader is imported
when a bag is read (``vinerow replay --help`` loads no rosbags).
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np

from vinerow.errors import BagError

InitialState = Literal["fresh", "bag"]  # where a replay's filter starts: its own x0, or the first recorded estimate
INITIAL_STATES: tuple[InitialState, ...] = ("fresh", "bag")
RECORDED_DECISION_TOPIC = "/motion_control/decision"  # vinerow.ros.motion_node: node motion_control, ~decision
RECORDED_CMD_VEL_TOPIC = "/cmd_vel"  # vinerow.ros.topics.PLANNER_CMD_VEL_GLOBAL, B.4 line 175
STAMP_TOLERANCE_S = 1e-3  # a recorded decision belongs to the frame whose stamp is this close (frames: 33 ms apart)
RECEIVE_WINDOW_S = 1.0  # a message without a stamp belongs to the last frame received at most this long before it
COMMAND_TOLERANCE = 1e-3  # m/s and rad/s: two commands agree when every component is this close


class ComparedFrame(Protocol):
    """What the comparison needs of a replayed frame (:class:`vinerow.io.replay.ReplayFrame`)."""

    @property
    def index(self) -> int: ...
    @property
    def stamp_s(self) -> float: ...
    @property
    def bag_time_s(self) -> float: ...
    @property
    def decision(self) -> str: ...
    @property
    def vx_mps(self) -> float: ...
    @property
    def vy_mps(self) -> float: ...
    @property
    def wz_radps(self) -> float: ...


Command = tuple[float, float, float]  # vx (m/s), vy (m/s), wz (rad/s), base_link


@dataclass(frozen=True)
class RecordedEstimate:
    """The robot's filter state in one recorded decision message."""

    stamp_s: float
    distance_m: float
    heading_deg: float
    distance_rate_mps: float = 0.0
    heading_rate_degps: float = 0.0
    # "filtered", or "raw" when the message carries no filtered heading (the wall's measured heading is used)
    heading_source: str = "filtered"
    decision: str = ""  # the decision recorded with it (the controller's state follows from it)

    def as_dict(self) -> dict[str, Any]:
        return {"stamp": self.stamp_s, "distance_m": self.distance_m, "heading_deg": self.heading_deg,
                "distance_rate_mps": self.distance_rate_mps, "heading_rate_degps": self.heading_rate_degps,
                "heading_source": self.heading_source, "decision": self.decision}


@dataclass(frozen=True)
class RecordedDecision:
    bag_time_s: float  # when the recorder received it
    stamp_s: float | None  # the frame stamp the robot decided on (None: the message has none)
    decision: str
    command: Command | None  # vx, vy, wz of the message, when it has them
    estimate: RecordedEstimate | None


@dataclass(frozen=True)
class RecordedCommand:
    bag_time_s: float
    command: Command


@dataclass
class Recording:
    """The robot's recorded decisions and commands (empty lists when the bag has none)."""

    decision_topic: str | None = None  # the topic, when the bag has it
    cmd_vel_topic: str | None = None
    decisions: list[RecordedDecision] = field(default_factory=list)
    commands: list[RecordedCommand] = field(default_factory=list)
    unreadable: int = 0  # messages of those topics that could not be read or parsed

    def first_estimate(self) -> RecordedEstimate | None:
        """The first recorded decision message that carries a filter state, or None."""
        return next((d.estimate for d in self.decisions if d.estimate is not None), None)


@dataclass(frozen=True)
class Disagreement:
    frame: int  # the replayed frame's index in the bag
    stamp_s: float
    time_s: float  # seconds after the first replayed frame
    recorded: str
    replayed: str


@dataclass(frozen=True)
class Agreement:
    """How many recorded decisions (or commands) the replay reproduced."""

    what: str  # "decisions" or "commands"
    topic: str
    recorded: int  # messages on the topic
    compared: int  # of them, paired with a replayed frame
    agree: int
    first_disagreement: Disagreement | None

    @property
    def agreement_pct(self) -> float | None:
        return 100.0 * self.agree / self.compared if self.compared else None

    def as_dict(self) -> dict[str, Any]:
        d = self.first_disagreement
        return {"topic": self.topic, "recorded": self.recorded, "compared": self.compared, "agree": self.agree,
                "agreement_pct": self.agreement_pct,
                "first_disagreement": None if d is None else {"frame": d.frame, "stamp": d.stamp_s, "time_s": d.time_s,
                                                              "recorded": d.recorded, "replayed": d.replayed}}

    def line(self) -> str:
        """One sentence for the replay's summary."""
        if not self.compared:
            return (f"{self.what}: {self.recorded} recorded on {self.topic}, none of them pairs with a replayed "
                    "frame")
        text = (f"{self.what}: {self.agreement_pct:.1f} % agree with the recorded ones ({self.agree} of "
                f"{self.compared} frames, {self.topic})")
        d = self.first_disagreement
        if d is not None:
            text += (f"; first disagreement at {d.time_s:.3f} s (frame {d.frame}, stamp {d.stamp_s:.3f} s): "
                     f"recorded {d.recorded}, replayed {d.replayed}")
        return text


# --- reading ------------------------------------------------------------------------------


def _number(d: dict[str, Any], *keys: str) -> float | None:
    for k in keys:
        v = d.get(k)
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            return float(v)
    return None


def _estimate(d: dict[str, Any], stamp_s: float | None, decision: str) -> RecordedEstimate | None:
    distance = _number(d, "filtered_distance_m")
    if distance is None or stamp_s is None:
        return None
    heading = _number(d, "filtered_heading_deg")
    source = "filtered"
    if heading is None:
        heading, source = _number(d, "heading_deg"), "raw"
    if heading is None:
        return None
    return RecordedEstimate(stamp_s, distance, heading, _number(d, "filtered_distance_rate_mps") or 0.0,
                            _number(d, "filtered_heading_rate_degps") or 0.0, source, decision)


def parse_decision(text: str, bag_time_s: float) -> RecordedDecision | None:
    """A motion-node decision message (JSON, or a bare action name); None when it is neither."""
    try:
        d = json.loads(text)
    except ValueError:
        d = text.strip()
    if isinstance(d, str):
        return RecordedDecision(bag_time_s, None, d, None, None) if d.isidentifier() else None
    if not isinstance(d, dict) or not isinstance(d.get("decision"), str):
        return None
    stamp = _number(d, "stamp")
    vx, vy, wz = _number(d, "vx"), _number(d, "vy"), _number(d, "wz")
    cmd = None if vx is None or vy is None or wz is None else (vx, vy, wz)
    return RecordedDecision(bag_time_s, stamp, d["decision"], cmd, _estimate(d, stamp, d["decision"]))


def _twist(msg: Any) -> Command:
    tw = getattr(msg, "twist", msg)  # geometry_msgs/TwistStamped or Twist
    return float(tw.linear.x), float(tw.linear.y), float(tw.angular.z)


def _messages(path: Path, topics: set[str]) -> Iterator[tuple[str, float, Any]]:
    """``(topic, bag_time_s, message)`` of ``topics``, in bag order; ``message`` None when it does not deserialize."""
    from vinerow.io.bags import BagReport, _format_of, _normalize, _open_indexed, _scan, _typestore

    fmt = _format_of(path)
    report = BagReport(path, fmt.name, "")
    typestore = _typestore(fmt)
    reader = _open_indexed(path, fmt, report)

    def decode(data: bytes | memoryview, msgtype: str) -> Any:
        try:
            return fmt.deserialize(typestore, bytes(data), msgtype)
        except Exception:  # a damaged message: counted as unreadable by the caller
            return None

    if reader is None:
        try:
            for raw in _scan(path, fmt, report):
                if raw.topic in topics:
                    yield raw.topic, raw.time_ns * 1e-9, decode(raw.data, raw.msgtype)
        except (struct.error, KeyError, UnicodeDecodeError):
            return
        return
    try:
        conns = [c for c in reader.connections if c.topic in topics]
        if conns:
            for c, t_ns, data in reader.messages(connections=conns):
                yield c.topic, t_ns * 1e-9, decode(data, _normalize(c.msgtype))
    except Exception:  # storage died mid-way: keep what was read (the cloud report has the details)
        return
    finally:
        reader.close()


def read_recording(path: Path | str, decision_topic: str = RECORDED_DECISION_TOPIC,
                   cmd_vel_topic: str = RECORDED_CMD_VEL_TOPIC) -> Recording:
    """The robot's decisions and commands recorded in the bag at ``path`` (empty when it has none)."""
    from vinerow.io.bags import _check_path

    path = Path(path)
    _check_path(path)
    rec = Recording()
    for topic, bag_time_s, msg in _messages(path, {decision_topic, cmd_vel_topic}):
        try:
            if topic == decision_topic:
                rec.decision_topic = topic
                parsed = parse_decision(str(msg.data), bag_time_s)
                if parsed is None:
                    raise ValueError("not a decision")
                rec.decisions.append(parsed)
            else:
                rec.cmd_vel_topic = topic
                rec.commands.append(RecordedCommand(bag_time_s, _twist(msg)))
        except (AttributeError, ValueError, TypeError):
            rec.unreadable += 1
    return rec


# --- comparing ------------------------------------------------------------------------------


class _FrameIndex:
    """Finds the replayed frame a recorded message belongs to: by stamp, else by receive time."""

    def __init__(self, frames: Sequence[ComparedFrame]) -> None:
        self.frames = frames
        self.stamps = np.array([f.stamp_s for f in frames], dtype=np.float64)
        self.by_stamp = np.argsort(self.stamps, kind="stable")
        self.received = np.array([f.bag_time_s for f in frames], dtype=np.float64)
        self.by_received = np.argsort(self.received, kind="stable")

    def at_stamp(self, stamp_s: float) -> int | None:
        s = self.stamps[self.by_stamp]
        k = int(np.searchsorted(s, stamp_s))
        best = min((j for j in (k - 1, k) if 0 <= j < len(s)), key=lambda j: abs(s[j] - stamp_s), default=None)
        if best is None or abs(s[best] - stamp_s) > STAMP_TOLERANCE_S:
            return None
        return int(self.by_stamp[best])

    def received_before(self, bag_time_s: float) -> int | None:
        r = self.received[self.by_received]
        k = int(np.searchsorted(r, bag_time_s, side="right")) - 1
        if k < 0 or bag_time_s - r[k] > RECEIVE_WINDOW_S:
            return None
        return int(self.by_received[k])


def _agreement(what: str, topic: str, recorded: int, pairs: list[tuple[int, str, str]],
               frames: Sequence[ComparedFrame]) -> Agreement:
    pairs.sort(key=lambda p: p[0])
    agree = sum(1 for _, r, p in pairs if r == p)
    first = next(((i, r, p) for i, r, p in pairs if r != p), None)
    if first is None:
        return Agreement(what, topic, recorded, len(pairs), agree, None)
    f = frames[first[0]]
    dis = Disagreement(f.index, f.stamp_s, f.stamp_s - frames[0].stamp_s, first[1], first[2])
    return Agreement(what, topic, recorded, len(pairs), agree, dis)


def compare_decisions(frames: Sequence[ComparedFrame], rec: Recording) -> Agreement | None:
    """The replayed decisions against the recorded ones, paired by frame stamp (None: nothing recorded)."""
    if rec.decision_topic is None:
        return None
    index = _FrameIndex(frames)
    paired: dict[int, tuple[int, str, str]] = {}
    for d in rec.decisions:
        i = index.at_stamp(d.stamp_s) if d.stamp_s is not None else index.received_before(d.bag_time_s)
        if i is not None and i not in paired:  # the first decision on a frame (later ones are no-wall ticks)
            paired[i] = (i, d.decision, frames[i].decision)
    return _agreement("decisions", rec.decision_topic, len(rec.decisions), list(paired.values()), frames)


def _fmt_command(c: Command) -> str:
    return f"vx {c[0]:+.3f} vy {c[1]:+.3f} wz {c[2]:+.3f}"


def _same(a: Command, b: Command) -> bool:
    return all(abs(x - y) <= COMMAND_TOLERANCE for x, y in zip(a, b, strict=True))


def compare_commands(frames: Sequence[ComparedFrame], rec: Recording) -> Agreement | None:
    """The replayed commands against the recorded ones (None: nothing recorded).

    From the decision messages when they carry ``vx, vy, wz`` (paired by stamp, exact), else from the
    cmd_vel topic, each message paired with the last frame received before it.
    """
    index = _FrameIndex(frames)
    recorded: list[tuple[int | None, Command]]
    with_cmd = [d for d in rec.decisions if d.command is not None]
    if rec.decision_topic is not None and with_cmd:
        topic = rec.decision_topic
        recorded = [(index.at_stamp(d.stamp_s) if d.stamp_s is not None else index.received_before(d.bag_time_s),
                     d.command) for d in with_cmd if d.command is not None]
    elif rec.cmd_vel_topic is not None:
        topic = rec.cmd_vel_topic
        recorded = [(index.received_before(c.bag_time_s), c.command) for c in rec.commands]
    else:
        return None
    paired: dict[int, tuple[int, str, str]] = {}
    for i, cmd in recorded:
        if i is None or i in paired:
            continue
        f = frames[i]
        mine = (f.vx_mps, f.vy_mps, f.wz_radps)
        paired[i] = (i, _fmt_command(cmd), _fmt_command(cmd) if _same(cmd, mine) else _fmt_command(mine))
    return _agreement("commands", topic, len(recorded), list(paired.values()), frames)


def require_estimate(rec: Recording, path: Path, decision_topic: str) -> RecordedEstimate:
    """The first recorded estimate, or :class:`BagError` saying why there is none."""
    est = rec.first_estimate()
    if est is not None:
        return est
    if rec.decision_topic is None:
        raise BagError(f"{path}: --initial-state bag needs the robot's recorded decisions, and the bag has no "
                       f"{decision_topic} topic (see --decision-topic)")
    raise BagError(f"{path}: --initial-state bag: none of the {len(rec.decisions)} messages on {decision_topic} "
                   "carries a filter state (filtered_distance_m and a heading)")
