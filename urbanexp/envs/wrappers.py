"""Our observations in the shapes other RL libraries take (README "Using the scenarios from other libraries").

The Dict observation nests the scene graph (``graph`` holds ``nodes``, ``adjacency`` and ``mask``), which
RLlib takes as it is but Stable-Baselines3's ``MultiInputPolicy`` refuses. ``FlattenGraph`` lifts every
nested array to a top-level key named by the schema's ``leaf_spaces`` (``graph/nodes``, ...): a flat Dict of
Boxes. ``FlatBox`` concatenates every array, in the same key order, into one float32 vector for a plain MLP
(CleanRL's style); ``segments`` says where each array lies and ``unflatten`` undoes it. A gym id takes either
form by name: ``gym.make("urbanexp/TownGrid-v0", observation="flat-dict")`` (or ``"box"``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from urbanexp.platform.errors import UrbanexpError
from urbanexp.platform.observations import leaf_spaces, leaf_values, nest_leaves


class FlattenGraph(gym.ObservationWrapper):
    """A flat Dict of Boxes: each nested array lifted to a top-level key (``graph/nodes``, ``graph/adjacency``,
    ``graph/mask``); the other keys, their spaces and values are unchanged."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = spaces.Dict(leaf_spaces(env.observation_space))

    def observation(self, observation: dict) -> dict:
        return leaf_values(observation)


class FlatBox(gym.ObservationWrapper):
    """One float32 Box: every array of the observation flattened and concatenated in ``leaf_spaces`` order
    (the camera's uint8 values as floats 0-255, unscaled); ``segments`` maps each leaf key to its
    (slice, shape)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        leaves = leaf_spaces(env.observation_space)
        self.segments: dict[str, tuple[slice, tuple[int, ...]]] = {}
        start = 0
        for key, space in leaves.items():
            size = int(np.prod(space.shape))
            self.segments[key] = (slice(start, start + size), tuple(space.shape))
            start += size
        low = np.concatenate([np.asarray(s.low, np.float32).ravel() for s in leaves.values()])
        high = np.concatenate([np.asarray(s.high, np.float32).ravel() for s in leaves.values()])
        self.observation_space = spaces.Box(low, high, dtype=np.float32)

    def observation(self, observation: dict) -> np.ndarray:
        leaves = leaf_values(observation)
        return np.concatenate([np.asarray(leaves[key], np.float32).ravel() for key in self.segments])

    def unflatten(self, vector: np.ndarray) -> dict:
        """One flat observation (or a batch, the leading axes kept) back into the nested Dict's arrays."""
        vector = np.asarray(vector)
        lead = vector.shape[:-1]
        return nest_leaves(
            {k: vector[..., where].reshape(*lead, *shape) for k, (where, shape) in self.segments.items()}
        )


# gym.make's ``observation=`` values -> the wrapper that gives that form ("dict": the env as it is).
OBSERVATION_FORMS: dict[str, type[gym.ObservationWrapper] | None] = {
    "dict": None,
    "flat-dict": FlattenGraph,
    "box": FlatBox,
}


def with_observation_form(env: gym.Env, form: str) -> gym.Env:
    """``env`` with its observation in ``form`` (a key of OBSERVATION_FORMS)."""
    if form not in OBSERVATION_FORMS:
        raise UrbanexpError(f"unknown observation form {form!r}; forms: {', '.join(OBSERVATION_FORMS)}")
    wrapper = OBSERVATION_FORMS[form]
    return env if wrapper is None else wrapper(env)
