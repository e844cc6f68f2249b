"""The one exception hierarchy of vinerow.

Every error the package raises on purpose is a :class:`VinerowError`.  The CLI
turns any of them into a one-line message and a non-zero exit status; library
users can catch the base class or a specific child.

Add new children here (never define exception classes elsewhere), grouped by
the layer that raises them.
"""

from __future__ import annotations


class VinerowError(Exception):
    """Base class of every error vinerow raises on purpose."""


class ConfigError(VinerowError, ValueError):
    """A configuration value or a command-line argument is out of range or inconsistent."""


# --- input data -------------------------------------------------------------


class InputError(VinerowError, ValueError):
    """Input data (arrays, files, messages) is malformed."""


class InvalidCloud(InputError):
    """A point cloud has the wrong shape, dtype, fields or no usable points."""


class PcdFormatError(InputError):
    """A PCD file is empty, truncated, garbled, or its header lies."""


class BagError(InputError):
    """A ROS bag cannot be read, has no such topic, or holds the wrong message type."""


class LogFormatError(InputError):
    """A CSV log (encoders, recorded runs) cannot be parsed at all."""


class InvalidWorld(InputError):
    """A simulator world description is missing fields or is geometrically impossible."""


# --- algorithms -------------------------------------------------------------


class PlaneNotFound(VinerowError):
    """No plane could be fitted: too few points, degenerate geometry, or no consensus."""


class EstimationError(VinerowError):
    """A filter or estimator was given inconsistent inputs (bad covariance, time going backwards)."""


class VehicleError(VinerowError):
    """The vehicle layer was asked for something impossible (unknown mode, bad geometry)."""


class SoilError(VinerowError, ValueError):
    """A wheel-soil computation has no physical answer (unknown soil, load the soil cannot carry)."""


class SimulationError(VinerowError):
    """The simulator cannot go on (bad scenario, diverged dynamics)."""


# --- edges ------------------------------------------------------------------


class RosUnavailable(VinerowError):
    """A ROS feature was requested but rospy or the ROS packages are not installed."""


class DeviceError(VinerowError):
    """A hardware device (gamepad) cannot be opened or read."""
