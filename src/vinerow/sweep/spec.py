"""A sweep's spec (YAML or a dict): which runs, checked in full before any run starts.

The format (docs/sweep.md has a complete example)::

    mode: grid                  # grid (every combination) | random (``samples`` draws)
    seeds: [0, 1, 2]            # or {start: 0, count: 10}; every combination runs with every seed
    samples: 20                 # random only: how many draws of the parameters
    draw_seed: 0                # random only: seed of the draws
    retries: 2                  # Dask re-runs a task that raised an unexpected error this many times
    parameters:
      scenario: [straight, curved]
      controller: [thesis, tracking]
      speed_mps: 0.4            # a plain value is the same for every run
      camera.dropout: [0.01, 0.1, 0.3]
      pipeline.tracking.law.k_e_per_m: {uniform: [0.5, 2.0]}   # random only: also log_uniform, integers

A list is an axis (grid: each value; random: one drawn uniformly).  A tied
axis sets several parameters together: ``controller+filter: [[thesis, thesis],
[tracking, cv]]`` is two runs per combination, not four.  To give a
list-valued field one fixed value, wrap it: ``world.canopy.thickness_m:
[[0.3, 0.6]]``.  Plain parameters: ``scenario``, ``controller``, ``filter``,
``speed_mps``, ``max_time_s``, ``world_file`` (a world JSON, relative to the
spec file); ``block.*`` generate the world (a world family,
:mod:`vinerow.sweep.family`); every other parameter is a dotted config field
(:mod:`vinerow.sweep.overrides`).

A run is a dict of parameter values plus ``seed``; its identity
(:func:`run_id`) is a hash of that dict, stable across processes, machines and
Python versions, which is what makes a sweep resumable.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vinerow.checks import check_choice, check_finite, check_integer, check_positive
from vinerow.errors import ConfigError, InputError
from vinerow.io.jsonable import to_jsonable
from vinerow.sweep.family import FAMILY, base_world_spec, check_block_field, has_own_world
from vinerow.sweep.overrides import apply_overrides, check_override, root_class, split_overrides

MODES = ("grid", "random")
PLAIN = ("scenario", "controller", "filter", "speed_mps", "max_time_s", "world_file")
DISTRIBUTIONS = ("uniform", "log_uniform", "integers")
SPEC_KEYS = ("mode", "seeds", "samples", "draw_seed", "retries", "parameters")
MAX_RUNS = 1_000_000


@dataclass(frozen=True)
class Distribution:
    """A random-mode draw: ``uniform`` or ``log_uniform`` in [low, high), ``integers`` in [low, high]."""

    kind: str
    low: float
    high: float

    def draw(self, rng: np.random.Generator) -> float | int:
        if self.kind == "uniform":
            return float(rng.uniform(self.low, self.high))
        if self.kind == "log_uniform":
            return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))
        return int(rng.integers(int(self.low), int(self.high), endpoint=True))


@dataclass(frozen=True)
class Run:
    """One task of a sweep: its identity and its parameters (``seed`` included)."""

    id: str
    params: dict[str, Any]


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep spec; :func:`expand` turns it into runs."""

    parameters: dict[str, Any]  # name -> fixed value | list of values (axis) | Distribution
    seeds: tuple[int, ...] = (0,)
    mode: str = "grid"
    samples: int = 1
    draw_seed: int = 0
    retries: int = 2
    source: Path | None = field(default=None, compare=False)


def run_id(params: Mapping[str, Any]) -> str:
    """A stable hash of a run's parameters: sha256 of their canonical JSON, 16 hex digits."""
    text = json.dumps(to_jsonable(dict(params)), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a YAML (or JSON) sweep spec; InputError if it cannot be read, ConfigError if it is wrong."""
    import yaml  # type: ignore[import-untyped]  # no stubs in the venv (types-PyYAML)

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot read sweep spec {p}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{p} is not a sweep spec: not a text (YAML) file") from None
    try:
        obj = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        line = f" at line {where.line + 1}" if where is not None else ""
        raise InputError(f"{p} is not valid YAML{line}: {getattr(exc, 'problem', None) or exc}") from None
    return parse_spec(obj, base_dir=p.parent, source=p)


def _seeds(value: Any) -> tuple[int, ...]:
    if isinstance(value, Mapping):
        unknown = set(value) - {"start", "count"}
        if unknown or "count" not in value:
            raise ConfigError(f"seeds must be a list or {{start: N, count: N}}, got {dict(value)!r}")
        start = check_integer(value.get("start", 0), "seeds.start", minimum=0)
        count = check_integer(value["count"], "seeds.count", minimum=1)
        return tuple(range(start, start + count))
    values = value if isinstance(value, list) else [value]
    if not values:
        raise ConfigError("seeds is empty: give at least one seed")
    seeds = tuple(check_integer(v, f"seeds[{i}]", minimum=0) for i, v in enumerate(values))
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"seeds has repeated values: {list(seeds)}")
    return seeds


def parse_spec(obj: Any, base_dir: Path | None = None, source: Path | None = None) -> SweepSpec:
    """Check a spec given as a dict (the parsed YAML); ``world_file`` paths are relative to ``base_dir``."""
    if not isinstance(obj, Mapping):
        raise ConfigError(f"a sweep spec is a mapping with a 'parameters' section, got {type(obj).__name__}")
    unknown = sorted(set(obj) - set(SPEC_KEYS))
    if unknown:
        raise ConfigError(f"unknown sweep spec key(s) {', '.join(map(repr, unknown))}; known: {', '.join(SPEC_KEYS)}")
    mode = check_choice(obj.get("mode", "grid"), "mode", MODES)
    params_in = obj.get("parameters")
    if not isinstance(params_in, Mapping) or not params_in:
        raise ConfigError("the sweep spec needs a non-empty 'parameters' mapping (at least a scenario)")
    if "seed" in params_in:
        raise ConfigError("give the seeds in the top-level 'seeds' list, not as a parameter")
    parameters = {str(k): _parameter(str(k), v, mode, base_dir) for k, v in params_in.items()}
    named = [n for k in parameters for n in k.split("+")]
    twice = sorted({n for n in named if named.count(n) > 1})
    if twice:
        raise ConfigError(f"parameter(s) {', '.join(map(repr, twice))} given twice (alone and in a tied axis)")
    spec = SweepSpec(
        parameters=parameters,
        seeds=_seeds(obj.get("seeds", [0])),
        mode=mode,
        samples=check_integer(obj.get("samples", 1), "samples", minimum=1),
        draw_seed=check_integer(obj.get("draw_seed", 0), "draw_seed", minimum=0),
        retries=check_integer(obj.get("retries", 2), "retries", minimum=0),
        source=source,
    )
    if mode == "grid" and "samples" in obj:
        raise ConfigError("'samples' is for mode: random; a grid runs every combination")
    count = _count(spec)
    if count > MAX_RUNS:
        raise ConfigError(f"the sweep has {count} runs, more than {MAX_RUNS}; narrow the grid")
    checked: set[str] = set()
    for run in expand(spec):  # the seed changes no config check: each combination once, with its first seed
        key = run_id({k: v for k, v in run.params.items() if k != "seed"})
        if key not in checked:
            checked.add(key)
            check_run(run.params)
    return spec


def _tied(name: str, value: Any, base_dir: Path | None) -> list[dict[str, Any]]:
    """A tied axis ``controller+filter: [[thesis, thesis], [tracking, cv]]``: one dict of values per entry."""
    names = name.split("+")
    if len(set(names)) != len(names) or not all(names):
        raise ConfigError(f"parameter {name!r}: a tied axis names different parameters, NAME+NAME")
    if not isinstance(value, list) or not value:
        raise ConfigError(f"parameter {name!r}: a tied axis is a non-empty list of [{', '.join(names)}] lists")
    out = []
    for entry in value:
        if not isinstance(entry, list) or len(entry) != len(names):
            raise ConfigError(f"parameter {name!r}: each entry must be a list of {len(names)} values "
                              f"[{', '.join(names)}], got {entry!r}")
        out.append({n: check_value(n, v, base_dir) for n, v in zip(names, entry, strict=True)})
    return out


def _parameter(name: str, value: Any, mode: str, base_dir: Path | None) -> Any:
    """A parameter's axis (list), fixed value or distribution, every value checked."""
    if "+" in name:
        return _tied(name, value, base_dir)
    if isinstance(value, Mapping):
        if mode != "random":
            raise ConfigError(f"parameter {name!r}: a distribution ({', '.join(DISTRIBUTIONS)}) needs mode: random")
        return _distribution(name, value)
    if isinstance(value, list):
        if not value:
            raise ConfigError(f"parameter {name!r} has an empty list of values: the grid would be empty")
        return [check_value(name, v, base_dir) for v in value]
    return check_value(name, value, base_dir)


def _distribution(name: str, value: Mapping[str, Any]) -> Distribution:
    if len(value) != 1 or next(iter(value)) not in DISTRIBUTIONS:
        raise ConfigError(f"parameter {name!r}: a distribution is one of {{uniform|log_uniform|integers: "
                          f"[low, high]}}, got {dict(value)!r}")
    kind, bounds = next(iter(value.items()))
    if not isinstance(bounds, list) or len(bounds) != 2:
        raise ConfigError(f"parameter {name!r}: {kind} needs [low, high], got {bounds!r}")
    if kind == "integers":
        low: float = check_integer(bounds[0], f"{name}.{kind}[0]")
        high: float = check_integer(bounds[1], f"{name}.{kind}[1]")
    elif kind == "log_uniform":
        low = check_positive(bounds[0], f"{name}.{kind}[0]")
        high = check_positive(bounds[1], f"{name}.{kind}[1]")
    else:
        low = check_finite(bounds[0], f"{name}.{kind}[0]")
        high = check_finite(bounds[1], f"{name}.{kind}[1]")
    if not low < high:
        raise ConfigError(f"parameter {name!r}: {kind} needs low < high, got {bounds!r}")
    dist = Distribution(kind, low, high)
    for probe in (low, high):  # the field must accept the values the draw gives
        check_value(name, int(probe) if kind == "integers" else float(probe), None)
    return dist


def check_value(name: str, value: Any, base_dir: Path | None) -> Any:
    """One value of a parameter, converted to its type; ConfigError if the name or the value is wrong."""
    if name.startswith(FAMILY + "."):
        return check_block_field(name, value)
    if "." in name:
        return check_override(name, value)
    if name == "scenario":
        from vinerow.sim.scenarios import SCENARIOS

        return check_choice(value, "scenario", tuple(SCENARIOS))
    if name == "controller":
        from vinerow.pipeline import CONTROLLERS

        return check_choice(value, "controller", CONTROLLERS.names())
    if name == "filter":
        from vinerow.pipeline import FILTERS

        return check_choice(value, "filter", FILTERS.names())
    if name in ("speed_mps", "max_time_s"):
        return check_positive(value, name)
    if name == "world_file":
        return _world_file(value, base_dir)
    raise ConfigError(f"unknown parameter {name!r}; plain parameters: {', '.join(PLAIN)}, or a dotted config "
                      f"field (camera.*, loop.*, pipeline.*, world.*) or a world family field (block.*)")


def _world_file(value: Any, base_dir: Path | None) -> str:
    from vinerow.sim.world import load_world

    if not isinstance(value, str) or not value:
        raise ConfigError(f"world_file must be a path, got {value!r}")
    path = Path(value)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    if not path.is_file():
        raise InputError(f"world_file {value!r}: no such file ({path})")
    load_world(path)  # a broken world file fails here, not in every run
    return str(path.resolve())


def _axes(spec: SweepSpec) -> list[tuple[str, list[Any]]]:
    return [(k, v) for k, v in spec.parameters.items() if isinstance(v, list)]


def _count(spec: SweepSpec) -> int:
    if spec.mode == "random":
        return spec.samples * len(spec.seeds)
    return math.prod(len(v) for _, v in _axes(spec)) * len(spec.seeds)


def _combinations(spec: SweepSpec) -> list[dict[str, Any]]:
    fixed = {k: v for k, v in spec.parameters.items() if not isinstance(v, (list, Distribution))}
    if spec.mode == "grid":
        axes = _axes(spec)
        names = [k for k, _ in axes]
        return [_merge(fixed, zip(names, combo, strict=True)) for combo in itertools.product(*(v for _, v in axes))]
    rng = np.random.default_rng(spec.draw_seed)
    out = []
    for _ in range(spec.samples):
        chosen: list[tuple[str, Any]] = []
        for name in sorted(spec.parameters):  # sorted: the draws do not depend on the YAML's key order
            value = spec.parameters[name]
            if isinstance(value, Distribution):
                chosen.append((name, value.draw(rng)))
            elif isinstance(value, list):
                chosen.append((name, value[int(rng.integers(len(value)))]))
        out.append(_merge(fixed, chosen))
    return out


def _merge(fixed: Mapping[str, Any], chosen: Iterable[tuple[str, Any]]) -> dict[str, Any]:
    """The fixed values plus one value of each axis (a tied axis gives several names at once)."""
    out = dict(fixed)
    for name, value in chosen:
        if "+" in name:
            out.update(value)
        else:
            out[name] = value
    return out


def expand(spec: SweepSpec) -> list[Run]:
    """Every run of the sweep in a fixed order (combinations, then seeds), each with its identity."""
    runs = []
    seen: set[str] = set()
    for combo in _combinations(spec):
        for seed in spec.seeds:
            params = {**combo, "seed": seed}
            rid = run_id(params)
            if rid not in seen:  # two random draws can coincide (a list axis alone)
                seen.add(rid)
                runs.append(Run(rid, params))
    return runs


def check_run(params: Mapping[str, Any]) -> None:
    """Apply a run's config overrides to the default configs, so their own range checks run before any run."""
    if has_own_world(params):
        _check_world(params)
    for root, overrides in split_overrides(params).items():
        if not overrides or root == "world":
            continue
        if root == "pipeline":
            apply_overrides(_base_pipeline(params), overrides, root)
        else:
            apply_overrides(root_class(root)(), overrides, root)


def _base_pipeline(params: Mapping[str, Any]) -> Any:
    """A PipelineConfig with the run's filter and (single-row) controller: the combination checks see them."""
    from vinerow.pipeline import PipelineConfig
    from vinerow.sim.scenarios import SCENARIOS

    sc = SCENARIOS[params.get("scenario", "default")]
    controller = params.get("controller") or sc.controller
    if sc.mission or controller == "mission":
        controller = "tracking"  # the mission's row sides come from the world at run time
    return PipelineConfig(filter=params.get("filter") or sc.filter, controller=controller)


def _check_world(params: Mapping[str, Any]) -> None:
    """Build the run's world spec (file, family or scenario) with its world.* fields and validate it."""
    from vinerow.sim.world import validate_spec

    try:
        spec = base_world_spec(params, int(params.get("seed", 0)))
        validate_spec(apply_overrides(spec, split_overrides(params)["world"], "world"))
    except InputError as exc:
        fields = ", ".join(k for k in params if k.startswith(("world.", FAMILY + ".")))
        raise ConfigError(f"the world of {fields}: {exc}") from None


def describe(spec: SweepSpec) -> dict[str, Any]:
    """The spec as plain JSON (what ``DIR/spec.json`` holds)."""
    params = {k: (v.__dict__ if isinstance(v, Distribution) else v) for k, v in spec.parameters.items()}
    return dict(to_jsonable({"mode": spec.mode, "seeds": list(spec.seeds), "samples": spec.samples,
                        "draw_seed": spec.draw_seed, "retries": spec.retries, "parameters": params,
                        "runs": _count(spec)}))
