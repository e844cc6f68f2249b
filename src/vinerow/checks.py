"""One validation family for every layer (like pytransform3d's ``check_*``).

Each ``check_*`` returns the value it was given, converted to the plain Python
type it checks for, or raises the error class the caller names (``error=``;
default :class:`~vinerow.errors.ConfigError`): configs raise ``ConfigError``,
input data ``InputError`` or a child of it (``InvalidWorld``, ...), the vehicle
layer ``VehicleError``.  The message always names the field, so a user sees
which value to change::

    speed = check_positive(config.speed_mps, "TrackingConfig.speed_mps")
    side = check_choice(spec["face"], "follow.face", tuple(WallSide), error=InvalidWorld)

Booleans are not numbers here (``True`` is not a speed), and NaN or infinity
is never finite, positive or in range.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import TypeVar

from vinerow.errors import ConfigError, VinerowError

T = TypeVar("T")
ErrorClass = type[VinerowError]


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_number(value: object, name: str, error: ErrorClass = ConfigError) -> float:
    """A real number (int or float, not bool), NaN and infinity included."""
    if not _is_number(value):
        raise error(f"{name} must be a number, got {value!r}")
    return float(value)  # type: ignore[arg-type]


def check_finite(value: object, name: str, error: ErrorClass = ConfigError) -> float:
    """A finite real number."""
    v = check_number(value, name, error)
    if not math.isfinite(v):
        raise error(f"{name} must be a finite number, got {value!r}")
    return v


def check_positive(value: object, name: str, error: ErrorClass = ConfigError, allow_zero: bool = False) -> float:
    """A finite number > 0 (``>= 0`` with ``allow_zero``)."""
    v = check_number(value, name, error)
    ok = math.isfinite(v) and (v >= 0 if allow_zero else v > 0)
    if not ok:
        what = "a finite number >= 0" if allow_zero else "a positive finite number"
        raise error(f"{name} must be {what}, got {value!r}")
    return v


def check_in_range(value: object, name: str, low: float, high: float, error: ErrorClass = ConfigError,
                   low_open: bool = False, high_open: bool = False) -> float:
    """A finite number in ``[low, high]`` (open at an end with ``low_open`` / ``high_open``)."""
    v = check_number(value, name, error)
    above = v > low if low_open else v >= low
    below = v < high if high_open else v <= high
    if not (math.isfinite(v) and above and below):
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
        raise error(f"{name} must be in {interval}, got {value!r}")
    return v


def check_integer(value: object, name: str, minimum: int | None = None, maximum: int | None = None,
                  error: ErrorClass = ConfigError) -> int:
    """An ``int`` (not bool, not a float with an integer value) within the optional bounds."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise error(f"{name} must be an integer, got {value!r}")
    if minimum is not None and value < minimum:
        raise error(f"{name} must be an integer >= {minimum}, got {value!r}")
    if maximum is not None and value > maximum:
        raise error(f"{name} must be an integer <= {maximum}, got {value!r}")
    return value


def check_choice(value: T, name: str, choices: Iterable[T], error: ErrorClass = ConfigError) -> T:
    """One of ``choices`` (compared with ``==``, so a ``StrEnum`` member matches its string)."""
    options = tuple(choices)
    if value not in options:
        listed = ", ".join(str(c) for c in options)
        raise error(f"{name} must be one of {listed}, got {value!r}")
    return value


def check_instance(value: object, name: str, kind: type[T], error: ErrorClass = ConfigError) -> T:
    """An instance of ``kind``."""
    if not isinstance(value, kind):
        raise error(f"{name} must be a {kind.__name__}, got {type(value).__name__}")
    return value


def check_optional_positive(value: object, name: str, error: ErrorClass = ConfigError) -> float | None:
    """None, or a positive finite number."""
    return None if value is None else check_positive(value, name, error)


def check_stamp(stamp_s: object, last_s: float | None, error: ErrorClass = ConfigError) -> float:
    """A finite time stamp in seconds, not before ``last_s`` (None: the first one)."""
    if not _is_number(stamp_s) or not math.isfinite(stamp_s):  # type: ignore[arg-type]
        raise error(f"stamp must be a finite number of seconds, got {stamp_s!r}")
    stamp = float(stamp_s)  # type: ignore[arg-type]
    if last_s is not None and stamp < last_s:
        raise error(f"time went backwards: stamp {stamp:.6f} s after {last_s:.6f} s")
    return stamp
