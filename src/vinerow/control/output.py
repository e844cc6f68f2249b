"""What every vinerow controller returns each step."""

from __future__ import annotations

from dataclasses import dataclass

from vinerow.records import Decision, VelocityCommand


@dataclass(frozen=True)
class ControlOutput:
    """A velocity command, the action it belongs to, and a human-readable reason.

    ``reason`` always says why the controller did what it did (which branch of
    the thesis tree, or why it slowed or stopped), so reports can show it.
    """

    command: VelocityCommand
    decision: Decision
    reason: str
