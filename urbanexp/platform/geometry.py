"""Angles and headings, defined once: radians, counter-clockwise from the +x axis (highway-env's frame).

Each helper keeps the exact floating-point expression the code used before it existed, so the
stock-versus-fast equivalence checks stay bit for bit.
"""

from __future__ import annotations

import numpy as np

TWO_PI = 2.0 * np.pi


def wrap_angle(angle):
    """``angle`` [rad] (a number or an array) wrapped to [-π, π]; ``np.angle`` of the unit phasor."""
    return np.angle(np.exp(1j * angle))


def heading(vector: np.ndarray) -> float:
    """Heading [rad] in [-π, π] of a 2-D vector."""
    return float(np.arctan2(vector[1], vector[0]))


def headings(vectors: np.ndarray) -> np.ndarray:
    """Heading [rad] in [-π, π] of each row of an (..., 2) array."""
    return np.arctan2(vectors[..., 1], vectors[..., 0])


def unit(angle):
    """The unit vector [cos, sin] at ``angle`` [rad] (a number)."""
    return np.array([np.cos(angle), np.sin(angle)])


def ccw(angle):
    """``angle`` [rad] taken to [0, 2π): the counter-clockwise sweep a difference of headings stands for."""
    return angle % TWO_PI


def signed_turn(u: np.ndarray, v: np.ndarray) -> float:
    """Signed angle [rad] from direction ``u`` to direction ``v``, positive counter-clockwise."""
    return float(np.arctan2(u[0] * v[1] - u[1] * v[0], u @ v))
