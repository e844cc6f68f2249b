"""vinerow: autonomous vineyard row following for a four-wheel-steer field robot.

The package is layered; each layer imports only the ones below it::

    errors, config, records, geometry      shared records, frames, transforms
    perception estimation vehicle terramechanics control   pure algorithms
    pipeline                               one camera frame -> one command
    sim                                    world, sensors, vehicle dynamics, scenarios
    io                                     PCD, bags, reports and plots
    ros, cli                               edges: the only places touching rospy / argv

The most used names are importable from the top (lazily: ``import vinerow``
loads neither numpy nor numba nor matplotlib)::

    from vinerow import fit_plane, RowPipeline, load_world, run_scenario

See docs/architecture.md and docs/api.md.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from importlib import import_module
from typing import Any

from vinerow._runtime import configure_numba_cache, package_version

configure_numba_cache()  # before any vinerow module imports numba: its disk cache goes to a per-user folder


def lazy_exports(package: str, exports: Mapping[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """Module ``__getattr__`` and ``__dir__`` for ``package`` that import each exported name's module on first use.

    ``exports`` maps a public name to the module defining it; the subpackages
    use this so that importing a package does not import its heavy modules.
    """

    def __getattr__(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(import_module(module), name)

    def __dir__() -> list[str]:
        return sorted({*import_module(package).__dict__, *exports})

    return __getattr__, __dir__


# Public name -> defining module.  No TYPE_CHECKING imports here: the top package sits below every layer
# (tests/test_architecture.py), so a type checker sees these names as Any; the subpackages' exports are typed.
_EXPORTS = {
    "fit_plane": "vinerow.perception.plane",
    "PlaneConfig": "vinerow.perception.plane",
    "RowPipeline": "vinerow.pipeline",
    "PipelineConfig": "vinerow.pipeline",
    "ThesisKalman": "vinerow.estimation.filters",
    "ConstantVelocityKalman": "vinerow.estimation.filters",
    "odometry_from_lines": "vinerow.estimation.odometry",
    "load_world": "vinerow.sim.world",
    "World": "vinerow.sim.world",
    "run_scenario": "vinerow.sim.scenarios",
    "read_pcd": "vinerow.io.pcd",
    "write_pcd": "vinerow.io.pcd",
    "write_run": "vinerow.io.report",
    "Plane": "vinerow.records",
    "Pose2D": "vinerow.records",
    "VelocityCommand": "vinerow.records",
    "WallMeasurement": "vinerow.records",
}
__all__ = [
    "ConstantVelocityKalman",
    "PipelineConfig",
    "Plane",
    "PlaneConfig",
    "Pose2D",
    "RowPipeline",
    "ThesisKalman",
    "VelocityCommand",
    "WallMeasurement",
    "World",
    "__version__",
    "fit_plane",
    "lazy_exports",
    "load_world",
    "odometry_from_lines",
    "read_pcd",
    "run_scenario",
    "write_pcd",
    "write_run",
]
_getattr, _dir = lazy_exports(__name__, _EXPORTS)


def __dir__() -> list[str]:
    return sorted({*_dir(), "__version__"})


def __getattr__(name: str) -> Any:
    """The exported name ``name``, its module imported on first use; ``__version__`` looked up when asked."""
    if name == "__version__":
        return package_version()
    return _getattr(name)
