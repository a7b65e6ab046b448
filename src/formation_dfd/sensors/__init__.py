"""Onboard sensors of Table 1 (plus the relative range/bearing sensor of Sec. II.A)."""

from formation_dfd.sensors.suite import ImuSpec, SensorSpec, SensorSuite, sample_periods

__all__ = ["ImuSpec", "SensorSpec", "SensorSuite", "sample_periods"]
