"""What a run saw and computed with, as short digests that a report can compare across runs.

Two runs of one seeded suite agree to the episode only while their observations and their arithmetic agree
bit for bit (docs/learning.md, "What moved quick's headline": the same code and packages on a CPU with
another vector instruction set trained another ppo-gnn). A run therefore carries, as tags:

- ``urbanexp.fingerprint.observations``: each modality of the run's first observation, rounded as the
  observation schema's scales allow (``observation_digest``): a sensor whose output moved by more than
  that rounding changes it, float noise below it does not.
- ``urbanexp.fingerprint.sensors``: the same digest of a fixed probe (one seeded town-grid reset and a few
  steps), so runs of different scenarios can still be compared.
- ``urbanexp.fingerprint.compute``: the exact bits of a fixed-seed forward and backward pass of ppo-gnn's
  encoder on that probe, and torch's CPU capability: arithmetic that rounds differently shows here.
- ``urbanexp.fingerprint.packages``: the versions of the packages that shape observations and arithmetic.
- ``urbanexp.fingerprint``: one short digest of the last three, the installation's fingerprint, which the
  report compares across the runs it draws from.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from importlib import metadata

import numpy as np

from urbanexp.platform import observations as schema

TAG_FINGERPRINT = "urbanexp.fingerprint"
TAG_OBSERVATIONS = "urbanexp.fingerprint.observations"
TAG_SENSORS = "urbanexp.fingerprint.sensors"
TAG_COMPUTE = "urbanexp.fingerprint.compute"
TAG_PACKAGES = "urbanexp.fingerprint.packages"

# The packages whose versions shape what the sensors write or how the networks compute.
SHAPING_PACKAGES = ("numpy", "torch", "highway-env", "gymnasium", "matplotlib", "scipy")
RESOLUTION = 1e-4  # float values are rounded to this many units of the network's input (value x schema scale)
DIGEST_CHARS = 8  # per modality
FINGERPRINT_CHARS = 12


def observation_digest(observation: Mapping) -> str:
    """``"camera:1a2b3c4d graph:… lidar:… telemetry:… valid:…"``: each key of one (unbatched) observation,
    rounded as its schema allows, hashed."""
    return " ".join(f"{key}:{_digest(_quantized(key, observation[key]))}" for key in sorted(observation))


def _quantized(key: str, value) -> list[np.ndarray]:
    if isinstance(value, Mapping):  # the graph: nodes by the node layout, adjacency and mask as they are
        return [a for k in sorted(value) for a in _quantized(f"{key}.{k}", value[k])]
    array = np.asarray(value)
    if array.dtype.kind in "biu":
        return [array]
    scales = _scales(key, array.shape[-1] if array.ndim else 0)
    return [np.rint(array.astype(np.float64) * scales / RESOLUTION).astype(np.int64)]


def _scales(key: str, size: int) -> np.ndarray | float:
    """Each column's network scale (1 where the schema gives 0, a value hidden from the networks, or describes
    no such array)."""
    layout = schema.layout_for(key, size)
    if layout is None:
        return 1.0
    scales = layout.scales.astype(np.float64)
    return np.where(scales == 0, 1.0, np.abs(scales))


def _digest(arrays: list[np.ndarray]) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(str(a.shape).encode())
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:DIGEST_CHARS]


def package_versions() -> str:
    """``"numpy 2.4.6, torch 2.13.0+cpu, …"`` for SHAPING_PACKAGES (``-`` for one not installed)."""

    def version(name: str) -> str:
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return "-"

    return ", ".join(f"{name} {version(name)}" for name in SHAPING_PACKAGES)


def installation_digest(sensors: str, compute: str, packages: str) -> str:
    """The installation's one fingerprint: a digest of the sensors' probe, the arithmetic and the packages."""
    return hashlib.sha256("\n".join((sensors, compute, packages)).encode()).hexdigest()[:FINGERPRINT_CHARS]
