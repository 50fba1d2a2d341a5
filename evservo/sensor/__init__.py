"""The DVS128 model: linear intensity images in, events out (:mod:`evservo.sensor.dvs`)."""

from .dvs import CROSSING_TOLERANCE, MIN_THRESHOLD, DVSSensor, SensorConfig, rgb_to_intensity, simulate

__all__ = ["CROSSING_TOLERANCE", "MIN_THRESHOLD", "DVSSensor", "SensorConfig", "rgb_to_intensity", "simulate"]
