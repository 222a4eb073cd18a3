"""Misbehavior detectors: one small module each, registered by name. Importing this package registers them all."""

from sumo_attacks.detectors.base import Alarm, Detector, Observation, alarms, build_detector, register, registered
from sumo_attacks.detectors import consistency, plausibility, residual  # noqa: F401  (registration)

__all__ = ["Alarm", "Detector", "Observation", "alarms", "build_detector", "register", "registered"]
