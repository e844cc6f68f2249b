"""Dotted config overrides (``camera.dropout``, ``pipeline.tracking.speed_mps``): checked against the dataclasses.

A sweep names any config field by its path from one of four roots:

``camera.*``    :class:`vinerow.sim.camera.CameraConfig` (the simulated D435; starts from the scenario's camera)
``loop.*``      :class:`vinerow.sim.loop.LoopConfig` (physics rate, odometry source, chassis, geometry, mount)
``pipeline.*``  :class:`vinerow.pipeline.PipelineConfig` and its nested configs (``pipeline.plane.crop.x_min_m``)
``world.*``     :class:`vinerow.sim.world.WorldSpec` of the scenario's (or the world file's) world
                (``world.canopy.porosity``, ``world.follow.distance_m``, ``world.soil``)

:func:`check_override` refuses an unknown field (listing the known ones), a
section given a plain value (``pipeline.tracking: 3``) and a value of the wrong
type, with :class:`~vinerow.errors.ConfigError`.  :func:`apply_overrides`
returns a copy of a config with the values replaced through
``dataclasses.replace``, so each dataclass's own ``__post_init__`` checks the
ranges too.
"""

from __future__ import annotations

import dataclasses
import functools
import types
import typing
from collections.abc import Mapping
from typing import Any

from vinerow.errors import ConfigError, VinerowError

ROOTS = ("camera", "loop", "pipeline", "world")
# fields a dotted name may not reach: they are built from the world or have their own root
FORBIDDEN = {
    "loop.camera": "use camera.* for the camera's settings",
    "pipeline.mission": "the mission is built from the block plan (the one derived from the world, or --plan)",
    "world.rows": "the rows are the scenario's (use a world file for other rows)",
    "world.seed": "the world's seed is the run's seed",
}


def root_class(root: str) -> type:
    """The dataclass a root names (imported on use: the sweep spec is parsed without loading the simulator)."""
    if root == "camera":
        from vinerow.sim.camera import CameraConfig

        return CameraConfig
    if root == "loop":
        from vinerow.sim.loop import LoopConfig

        return LoopConfig
    if root == "pipeline":
        from vinerow.pipeline import PipelineConfig

        return PipelineConfig
    if root == "world":
        from vinerow.sim.world import WorldSpec

        return WorldSpec
    raise ConfigError(f"unknown config root {root!r}; known: {', '.join(ROOTS)}")


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _dataclass_of(tp: Any) -> type | None:
    """The dataclass in ``tp`` (``X`` or ``X | None``), or None."""
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return tp
    if isinstance(tp, types.UnionType) or typing.get_origin(tp) is typing.Union:
        inner = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(inner) == 1:
            return _dataclass_of(inner[0])
    return None


def field_type(name: str) -> Any:
    """The annotated type of a dotted field (``pipeline.tracking.speed_mps`` -> float); ConfigError if none."""
    parts = name.split(".")
    if len(parts) < 2 or parts[0] not in ROOTS:
        raise ConfigError(f"unknown parameter {name!r}: a config field is ROOT.FIELD with ROOT one of "
                          f"{', '.join(ROOTS)}")
    for prefix, why in FORBIDDEN.items():
        if name == prefix or name.startswith(prefix + "."):
            raise ConfigError(f"parameter {name!r} cannot be swept: {why}")
    cls: type | None = root_class(parts[0])
    tp: Any = cls
    for i, part in enumerate(parts[1:], start=1):
        if cls is None:
            raise ConfigError(f"unknown config field {name!r}: {'.'.join(parts[:i])} is not a section")
        hints = _hints(cls)
        if part not in hints or part not in {f.name for f in dataclasses.fields(cls)}:
            known = ", ".join(f.name for f in dataclasses.fields(cls))
            raise ConfigError(f"unknown config field {name!r}: {cls.__name__} has no field {part!r}; "
                              f"its fields: {known}")
        tp = hints[part]
        cls = _dataclass_of(tp)
    if cls is not None:
        known = ", ".join(f.name for f in dataclasses.fields(cls))
        raise ConfigError(f"config field {name!r} is a section ({cls.__name__}); set its fields instead "
                          f"({name}.FIELD with FIELD one of {known})")
    return tp


def _convert(value: Any, tp: Any, name: str) -> Any:
    """``value`` as type ``tp`` (a YAML list becomes a tuple; an int is a float), or ConfigError."""
    origin = typing.get_origin(tp)
    if isinstance(tp, types.UnionType) or origin is typing.Union:
        options = typing.get_args(tp)
        if value is None and type(None) in options:
            return None
        for option in options:
            if option is type(None):
                continue
            try:
                return _convert(value, option, name)
            except ConfigError:
                continue
        raise ConfigError(f"config field {name!r} must be {_describe(tp)}, got {value!r}")
    if origin is typing.Literal:
        if value in typing.get_args(tp):
            return value
        raise ConfigError(f"config field {name!r} must be one of {typing.get_args(tp)}, got {value!r}")
    if origin is tuple:
        return _convert_tuple(value, tp, name)
    if tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif tp in (bool, str):
        if isinstance(value, tp):
            return value
    elif tp is Any:
        return value
    else:
        raise ConfigError(f"config field {name!r} has type {_describe(tp)}, which a sweep cannot set")
    raise ConfigError(f"config field {name!r} must be {_describe(tp)}, got {value!r}")


def _convert_tuple(value: Any, tp: Any, name: str) -> tuple[Any, ...]:
    args = typing.get_args(tp)
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"config field {name!r} must be a list ({_describe(tp)}), got {value!r}")
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(_convert(v, args[0], f"{name}[{i}]") for i, v in enumerate(value))
    if len(value) != len(args):
        raise ConfigError(f"config field {name!r} must be a list of {len(args)} values, got {value!r}")
    return tuple(_convert(v, a, f"{name}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True)))


def _describe(tp: Any) -> str:
    if isinstance(tp, type) and typing.get_origin(tp) is None:
        return tp.__name__
    return str(tp).replace("typing.", "")


def check_override(name: str, value: Any) -> Any:
    """The value of a dotted config field converted to the field's type; ConfigError if either is wrong."""
    return _convert(value, field_type(name), name)


def replace_path(obj: Any, path: list[str], value: Any, where: str) -> Any:
    """``obj`` with the field at ``path`` (a list of names) set to an already checked ``value``."""
    head = path[0]
    if len(path) > 1:
        value = replace_path(getattr(obj, head), path[1:], value, f"{where}.{head}")
    try:
        return dataclasses.replace(obj, **{head: value})
    except VinerowError as exc:
        raise ConfigError(f"{where}.{head}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}.{head}: {exc}") from None


def apply_overrides(config: Any, overrides: Mapping[str, Any], root: str) -> Any:
    """A copy of ``config`` (an instance of ``root``'s class) with ``{"root.a.b": value}`` replaced.

    Each value is checked (:func:`check_override`) and each touched dataclass
    is rebuilt, so its ``__post_init__`` range checks run; their errors come
    out as ConfigError naming the field.
    """
    for name, raw in overrides.items():
        value = check_override(name, raw)
        parts = name.split(".")
        if parts[0] != root:
            raise ConfigError(f"override {name!r} is not under {root}.")
        config = replace_path(config, parts[1:], value, root)
    return config


def split_overrides(params: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """The dotted config fields of a run grouped by root: ``{"camera": {"camera.dropout": 0.3}, ...}``."""
    out: dict[str, dict[str, Any]] = {root: {} for root in ROOTS}
    for name, value in params.items():
        if "." in name:
            root = name.split(".", 1)[0]
            if root == "block":
                continue  # a world family (vinerow.sweep.family), not a config field
            if root not in out:
                field_type(name)  # raises the one-line error naming the roots
            out[root][name] = value
    return out
