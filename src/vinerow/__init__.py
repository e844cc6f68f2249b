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

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("vinerow")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
