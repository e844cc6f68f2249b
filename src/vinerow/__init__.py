"""vinerow: autonomous vineyard row following for a four-wheel-steer field robot.

The package is layered; each layer imports only the ones below it::

    errors, config, records, geometry      shared records, frames, transforms
    perception estimation vehicle terramechanics control   pure algorithms
    pipeline                               one camera frame -> one command
    sim                                    world, sensors, vehicle dynamics, scenarios
    io                                     PCD, bags, reports and plots
    ros, cli                               edges: the only places touching rospy / argv

See docs/architecture.md.
"""

from __future__ import annotations

from vinerow._runtime import configure_numba_cache, package_version

configure_numba_cache()  # before any vinerow module imports numba: its disk cache goes to a per-user folder

__all__ = ["__version__"]


def __getattr__(name: str) -> str:
    """``vinerow.__version__``, looked up on first use (importlib.metadata costs ``vinerow --help`` its speed)."""
    if name == "__version__":
        return package_version()
    raise AttributeError(f"module 'vinerow' has no attribute {name!r}")
