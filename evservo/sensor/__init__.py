"""The DVS128 model: linear intensity images in, events out (:mod:`evservo.sensor.dvs`)."""

from .config import CROSSING_TOLERANCE, MIN_THRESHOLD, SensorConfig
from .dvs import RGB_LUMA_WEIGHTS, DVSSensor, rgb_to_intensity, simulate

__all__ = [
    "CROSSING_TOLERANCE",
    "MIN_THRESHOLD",
    "RGB_LUMA_WEIGHTS",
    "DVSSensor",
    "SensorConfig",
    "rgb_to_intensity",
    "simulate",
]
