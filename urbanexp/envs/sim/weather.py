"""Weather effects on the simulation's dynamics (the sensor effects are in sensors/weather.py)."""

from __future__ import annotations

from urbanexp.envs.config import WeatherConfig


def friction(w: WeatherConfig) -> float:
    """Tyre friction factor μ in (0, 1]: scales acceleration and braking limits."""
    return 1.0 - 0.07 * w.severity if w.kind == "rain" else 1.0
