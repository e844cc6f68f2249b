"""vinerow.estimation: what the robot believes: the row filters (the thesis Kalman filter, the
constant-velocity Kalman filter with odometry), wheel odometry from encoder counts, wheel slip and
soil-parameter estimation.

Filters take :class:`~vinerow.records.WallMeasurement` records and return
:class:`~vinerow.records.RowEstimate`; odometry takes encoder readings (or
the lines of an encoder CSV log, :func:`odometry_from_lines`).  Lazy imports.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vinerow import lazy_exports

if TYPE_CHECKING:
    from vinerow.estimation.filters import (
        ConstantVelocityKalman,
        CVKalmanConfig,
        RowFilter,
        ThesisKalman,
        ThesisKalmanConfig,
        measurement_vector,
    )
    from vinerow.estimation.localisation import RowAnchoring
    from vinerow.estimation.odometry import (
        CSV_HEADER,
        EncoderReading,
        OdometryConfig,
        OdometryEstimate,
        OdometryResult,
        WheelOdometry,
        format_encoder_line,
        odometry_from_lines,
        parse_encoder_line,
    )
    from vinerow.estimation.slip import SlipEstimate, SlipEstimator, SlipEstimatorConfig
    from vinerow.estimation.soil_params import DominantParamFilter, DominantParams, estimate_dominant_params

_EXPORTS = {
    "ThesisKalman": "vinerow.estimation.filters",
    "ThesisKalmanConfig": "vinerow.estimation.filters",
    "ConstantVelocityKalman": "vinerow.estimation.filters",
    "CVKalmanConfig": "vinerow.estimation.filters",
    "RowFilter": "vinerow.estimation.filters",
    "RowAnchoring": "vinerow.estimation.localisation",
    "measurement_vector": "vinerow.estimation.filters",
    "CSV_HEADER": "vinerow.estimation.odometry",
    "EncoderReading": "vinerow.estimation.odometry",
    "OdometryConfig": "vinerow.estimation.odometry",
    "OdometryEstimate": "vinerow.estimation.odometry",
    "OdometryResult": "vinerow.estimation.odometry",
    "WheelOdometry": "vinerow.estimation.odometry",
    "format_encoder_line": "vinerow.estimation.odometry",
    "odometry_from_lines": "vinerow.estimation.odometry",
    "parse_encoder_line": "vinerow.estimation.odometry",
    "SlipEstimate": "vinerow.estimation.slip",
    "SlipEstimator": "vinerow.estimation.slip",
    "SlipEstimatorConfig": "vinerow.estimation.slip",
    "DominantParamFilter": "vinerow.estimation.soil_params",
    "DominantParams": "vinerow.estimation.soil_params",
    "estimate_dominant_params": "vinerow.estimation.soil_params",
}
__all__ = [
    "CSV_HEADER",
    "CVKalmanConfig",
    "ConstantVelocityKalman",
    "DominantParamFilter",
    "DominantParams",
    "EncoderReading",
    "OdometryConfig",
    "OdometryEstimate",
    "OdometryResult",
    "RowAnchoring",
    "RowFilter",
    "SlipEstimate",
    "SlipEstimator",
    "SlipEstimatorConfig",
    "ThesisKalman",
    "ThesisKalmanConfig",
    "WheelOdometry",
    "estimate_dominant_params",
    "format_encoder_line",
    "measurement_vector",
    "odometry_from_lines",
    "parse_encoder_line",
]
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
