"""Block plan files (docs/plan-format.md): JSON or YAML, read bounded, every error one line naming the field."""

from __future__ import annotations

import json
from pathlib import Path

from vinerow.control.plan import BlockPlan
from vinerow.errors import ConfigError, InputError
from vinerow.files import read_regular_file

MAX_PLAN_FILE_BYTES = 16 * 1024 * 1024  # a plan with row end points of 1,000 rows is well under 1 MiB


def load_plan(path: str | Path) -> BlockPlan:
    """Read and check a block plan (JSON, or YAML for ``.yaml`` / ``.yml``); InputError naming the file and field."""
    import yaml  # type: ignore[import-untyped]  # no stubs in the venv (types-PyYAML)

    p = Path(path)
    data = read_regular_file(p, MAX_PLAN_FILE_BYTES, "plan file", InputError)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{p} is not a plan file: not a text (JSON or YAML) file") from None
    try:
        obj = yaml.safe_load(text) if p.suffix.lower() in (".yaml", ".yml") else json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{p} is not valid JSON: {exc.msg} at line {exc.lineno}") from None
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        line = f" at line {where.line + 1}" if where is not None else ""
        raise InputError(f"{p} is not valid YAML{line}: {getattr(exc, 'problem', None) or exc}") from None
    except RecursionError:
        raise InputError(f"{p} is not a plan file: nested too deeply") from None
    try:
        return BlockPlan.from_dict(obj)
    except ConfigError as exc:
        raise InputError(f"{p}: {exc}") from None
