"""The package's layers import only downwards, and only vinerow.ros imports rospy."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "vinerow"

# Layer of each top-level module or subpackage; a module may import only strictly lower layers
# (and itself). Level-1 siblings do not import each other.
LAYERS: dict[str, int] = {
    "errors": 0,
    "checks": 0,
    "files": 0,
    "records": 0,
    "config": 0,
    "geometry": 0,
    "perception": 1,
    "estimation": 1,
    "vehicle": 1,
    "terramechanics": 1,
    "control": 1,
    "pipeline": 2,
    "sim": 3,
    "io": 4,
    "ros": 5,
    "sweep": 5,  # runs simulations (sim) and writes files with io's helpers; the CLI calls it
    "cli": 6,  # the command line may start the ROS nodes (vinerow ros)
    "__main__": 7,
    "__init__": 0,
    "_runtime": 0,  # process set-up before numba loads (its cache folder); standard library only
}
ZERO_ORDER = {"_runtime": 0, "errors": 0, "checks": 1, "files": 1, "records": 1, "config": 1, "geometry": 2}
ROS_MODULES = {"rospy", "roslib", "rosbag", "tf2_ros", "tf2_py", "genpy", "roslaunch", "rosgraph",
               "sensor_msgs", "std_msgs", "geometry_msgs", "nav_msgs", "tf"}


def _unit(path: Path) -> str:
    rel = path.relative_to(SRC).parts
    return rel[0].removesuffix(".py")


def _imports(path: Path) -> list[tuple[str, int]]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out: list[tuple[str, int]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.module, node.lineno))
    return out


def test_every_unit_has_a_layer() -> None:
    units = {_unit(p) for p in SRC.rglob("*.py")}
    assert units <= set(LAYERS), f"add these to LAYERS: {units - set(LAYERS)}"


def test_imports_only_go_down() -> None:
    bad = []
    for path in SRC.rglob("*.py"):
        me = _unit(path)
        for name, line in _imports(path):
            parts = name.split(".")
            if parts[0] != "vinerow" or len(parts) < 2:
                continue
            other = parts[1]
            if other == me or other == "__init__":
                continue
            if LAYERS[other] > LAYERS[me] or (LAYERS[other] == LAYERS[me] and LAYERS[me] != 0):
                bad.append(f"{path.relative_to(SRC)}:{line} ({me}, layer {LAYERS[me]}) imports {name}")
            if LAYERS[me] == 0 and LAYERS[other] == 0 and ZERO_ORDER[other] > ZERO_ORDER.get(me, 3):
                bad.append(f"{path.relative_to(SRC)}:{line} imports {name} (bottom-layer order)")
    assert not bad, "\n".join(bad)


def test_only_ros_imports_rospy() -> None:
    bad = []
    for path in SRC.rglob("*.py"):
        if _unit(path) == "ros":
            continue
        for name, line in _imports(path):
            if name.split(".")[0] in ROS_MODULES:
                bad.append(f"{path.relative_to(SRC)}:{line} imports {name}")
    assert not bad, "\n".join(bad)


def test_core_has_no_sleep_or_wall_clock() -> None:
    core = ("perception", "estimation", "vehicle", "terramechanics", "control", "geometry", "records", "config")
    bad = []
    for path in SRC.rglob("*.py"):
        if _unit(path) not in core:
            continue
        text = path.read_text()
        for needle in ("time.sleep", "time.time(", "datetime.now", "np.random.seed", "np.random.rand"):
            if needle in text:
                bad.append(f"{path.relative_to(SRC)} uses {needle}")
    assert not bad, "\n".join(bad)


def _annotation_names(node: ast.AST | None) -> set[str]:
    """Every name and attribute in an annotation (strings, as under ``from __future__ import annotations``, parsed)."""
    if node is None:
        return set()
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return _annotation_names(ast.parse(node.value, mode="eval").body)
    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)} | {
        n.attr for n in ast.walk(node) if isinstance(n, ast.Attribute)}


TRUTH_TYPES = {"World", "Face", "WorldSpec", "RowSpec"}


def test_no_truth_reaches_control_or_estimation() -> None:
    """Nothing under control/ or estimation/ imports the simulator or takes a World or a Face (issue 14).

    Controllers, filters and the mission get only sensors, odometry and a plan: no parameter, return value or
    field of theirs is annotated with the simulator's world types, and none is called ``world``.
    """
    bad = []
    for path in SRC.rglob("*.py"):
        if _unit(path) not in ("control", "estimation"):
            continue
        where = path.relative_to(SRC)
        for name, line in _imports(path):
            if name.startswith("vinerow.sim"):
                bad.append(f"{where}:{line} imports {name}")
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                args = [*node.args.posonlyargs, *node.args.args, *node.args.kwonlyargs]
                args += [a for a in (node.args.vararg, node.args.kwarg) if a is not None]
                for a in args:
                    if _annotation_names(a.annotation) & TRUTH_TYPES or a.arg in ("world", "face", "faces"):
                        bad.append(f"{where}:{node.lineno} {node.name}({a.arg}) takes the simulator's world")
                if _annotation_names(node.returns) & TRUTH_TYPES:
                    bad.append(f"{where}:{node.lineno} {node.name} returns the simulator's world")
            elif isinstance(node, ast.AnnAssign) and _annotation_names(node.annotation) & TRUTH_TYPES:
                bad.append(f"{where}:{node.lineno} a field annotated with the simulator's world")
    assert not bad, "\n".join(bad)


def test_the_mission_factory_gets_only_the_plan() -> None:
    """The pipeline builds the mission from ``PipelineConfig.mission``: a MissionConfig of a plan and settings.

    No field of MissionConfig or BlockPlan holds the simulator's world, a face, or a mapped row line.
    """
    import dataclasses

    from vinerow.control.plan import BlockPlan
    from vinerow.control.rows import MissionConfig

    assert {f.name: f.type for f in dataclasses.fields(MissionConfig)}["plan"] == "BlockPlan"
    for cls in (MissionConfig, BlockPlan):
        for f in dataclasses.fields(cls):
            names = _annotation_names(ast.Constant(f.type) if isinstance(f.type, str) else None)
            assert not names & (TRUTH_TYPES | {"RowSide"}), f"{cls.__name__}.{f.name}: {f.type}"
