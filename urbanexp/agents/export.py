"""A trained policy's deterministic actor as ONNX, checked against torch on recorded observations.

An agent that can be exported implements ``deterministic_actor()``: a torch module that takes the
observation's arrays as positional tensors, in the order of ``observation_keys(space)`` (nested keys
joined with "/", e.g. ``graph/nodes``), and returns the actions in [-1, 1]. The ONNX inputs carry those
names, with a dynamic batch axis; inputs the actor never reads (an ablated pathway) are left out of the
graph, so feed it with ``session_inputs``.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from urbanexp.platform.errors import UrbanexpError
from urbanexp.platform.observations import LEAF_SEPARATOR, leaf_spaces, nest_leaves

TOLERANCE = 1e-4  # largest |onnx - torch| action difference accepted on the recorded observations
OPSET = 17


class ExportError(UrbanexpError):
    """An agent that cannot be exported, or an export that does not match torch."""


def observation_keys(space: gym.spaces.Dict) -> list[str]:
    """Leaf keys of a (nested) Dict space, nested ones joined with "/"."""
    return list(leaf_spaces(space))


def flat_arrays(observations: dict[str, Any], keys: list[str]) -> list[np.ndarray]:
    """The arrays of a batch of observations in ``keys`` order."""

    def leaf(key: str) -> np.ndarray:
        value: Any = observations
        for part in key.split(LEAF_SEPARATOR):
            value = value[part]
        return np.ascontiguousarray(value)

    return [leaf(k) for k in keys]


def nest(keys: list[str], tensors) -> dict[str, Any]:
    """Positional tensors back into the observation dict an encoder reads."""
    return nest_leaves(dict(zip(keys, tensors, strict=True)))


def session_inputs(session, keys: list[str], arrays: list[np.ndarray]) -> dict[str, np.ndarray]:
    """The feed for an onnxruntime session: the arrays of the inputs its graph kept."""
    kept = {i.name for i in session.get_inputs()}
    return {k: a for k, a in zip(keys, arrays, strict=True) if k in kept}


def actor_module(agent) -> nn.Module:
    make = getattr(agent, "deterministic_actor", None)
    if make is None:
        raise ExportError(
            f"agent '{agent.name}' has no deterministic torch actor to export; exportable agents: those that "
            "implement deterministic_actor() (ppo-gnn)"
        )
    return make().eval()


def export_onnx(agent, path: str | Path, observations: dict[str, Any]) -> float:
    """Write ``agent``'s deterministic actor to ``path`` as ONNX and return the largest action difference
    between onnxruntime and torch over the batch ``observations``; raises ExportError above TOLERANCE."""
    import onnxruntime

    keys = observation_keys(agent.observation_space)
    arrays = flat_arrays(observations, keys)
    module = actor_module(agent)
    example = tuple(torch.as_tensor(a[:1]) for a in arrays)
    buffer = io.BytesIO()
    with torch.no_grad():
        torch.onnx.export(
            module,
            example,
            buffer,
            input_names=keys,
            output_names=["action"],
            dynamic_axes={**{k: {0: "batch"} for k in keys}, "action": {0: "batch"}},
            opset_version=OPSET,
            dynamo=False,
        )
        expected = module(*(torch.as_tensor(a) for a in arrays)).numpy()
    session = onnxruntime.InferenceSession(buffer.getvalue(), providers=["CPUExecutionProvider"])
    got = session.run(["action"], session_inputs(session, keys, arrays))[0]
    error = float(np.max(np.abs(got - expected)))
    if not error <= TOLERANCE:
        raise ExportError(f"the ONNX policy differs from torch by {error:.2e} (> {TOLERANCE:.0e}); nothing written")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(buffer.getvalue())
    return error
