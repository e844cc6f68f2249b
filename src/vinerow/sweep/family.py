"""The world a sweep run starts from: a world file, a generated block (``block.*``) or the scenario's own world.

``block.rows``, ``block.spacing_m``, ``block.length_m``, ``block.curvature_m``
and ``block.soil`` make a *world family*: the run's world is
:func:`vinerow.sim.world.block_spec` with those arguments and the run's seed
(straight or bent rows, no gaps) instead of the scenario's world; the
scenario still gives the start, the camera and the controller.  ``world.*``
fields apply on top of whichever world it is.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

from vinerow.checks import check_integer, check_positive
from vinerow.errors import ConfigError

FAMILY = "block"
BLOCK_FIELDS = ("rows", "spacing_m", "length_m", "curvature_m", "soil")


def check_block_field(name: str, value: Any) -> Any:
    """A ``block.*`` value converted to block_spec's type; ConfigError for an unknown field or a wrong value."""
    field = name.split(".", 1)[1]
    if field == "rows":
        return check_integer(value, name, minimum=1)
    if field in ("spacing_m", "length_m"):
        return check_positive(value, name)
    if field == "curvature_m":
        from vinerow.checks import check_finite

        return check_finite(value, name)
    if field == "soil":
        if not isinstance(value, str):
            raise ConfigError(f"{name} must be a soil name, got {value!r}")
        return value
    raise ConfigError(f"unknown world family field {name!r}; block.* fields: {', '.join(BLOCK_FIELDS)}")


def block_kwargs(params: Mapping[str, Any]) -> dict[str, Any]:
    """block_spec's arguments from a run's ``block.*`` parameters (empty: no family)."""
    prefix = FAMILY + "."
    return {k[len(prefix):]: v for k, v in params.items() if k.startswith(prefix)}


@functools.cache
def _world_file_spec(path: str) -> Any:
    from vinerow.sim.world import load_world

    return load_world(path).spec


def base_world_spec(params: Mapping[str, Any], seed: int) -> Any:
    """The WorldSpec a run starts from, before its ``world.*`` fields."""
    from vinerow.sim.scenarios import get_scenario
    from vinerow.sim.world import block_spec

    block = block_kwargs(params)
    if params.get("world_file"):
        if block:
            raise ConfigError("world_file and block.* both give the world: use one of them")
        return _world_file_spec(str(params["world_file"]))
    if block:
        return block_spec(seed=seed, name=FAMILY, **block)
    return get_scenario(params.get("scenario", "default")).world(seed)


def has_own_world(params: Mapping[str, Any]) -> bool:
    """True if the run does not use its scenario's world unchanged (a world file, a family or world.* fields)."""
    return any(k == "world_file" or k.startswith((FAMILY + ".", "world.")) for k in params)
