"""Explicit seeds: one SeedSequence per run, spawned per worker and per episode."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np


def child_seeds(seed: int, count: int, purpose: str = "") -> list[int]:
    """``count`` independent 32-bit seeds derived from ``seed`` (and a purpose tag, so streams differ)."""
    entropy = [seed] + [ord(c) for c in purpose]
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(entropy).spawn(count)]


def endless_seeds(seed: int) -> Iterator[int]:
    """An endless, reproducible stream of episode seeds (training draws one per episode)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    while True:
        yield int(rng.integers(2**31 - 1))
