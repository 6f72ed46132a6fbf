"""Sensor wrappers: each adds one key of the Dict observation from the env's ``scene()``.

These are 2-D sensors synthesized from the simulator state (see docs/sensors.md), standing in for
the paper's 64-beam LiDAR, RGB cameras and GPS/IMU.
"""

from urbanexp.envs.sensors.camera import CameraObservation
from urbanexp.envs.sensors.graph import GraphObservation
from urbanexp.envs.sensors.lidar import LidarObservation
from urbanexp.envs.sensors.telemetry import TelemetryObservation

__all__ = ["CameraObservation", "GraphObservation", "LidarObservation", "TelemetryObservation"]
