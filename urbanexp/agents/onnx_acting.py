"""Acting through onnxruntime: an actor-critic's action head and value from its ONNX graph, for the processes
that only act (rollout workers and evaluation tasks).

The graph is traced once per agent; every new set of weights (a broadcast, a checkpoint) is written into a
copy of the graph's initializers and a fresh session is built from it (about 30 ms for ppo-gnn's 2.9 MB,
against seconds of rollout per broadcast). The weights go into the model itself, not through
``SessionOptions.add_initializer``: onnxruntime folds constants from the model's own initializers when it
builds a session, so overridden values were partly ignored (measured: 2e-4 off torch after one update).

Measured on this machine (one thread, ppo-gnn with every sensor): batch 2, 0.27 ms against torch's 2.9 ms
for ``act``; batch 16, 1.5 against 3.6 ms. The outputs match torch to about 1e-8; ``TOLERANCE`` (relative to
the outputs' size) is what a session must meet on its example, or the agent acts through torch from then on.

A process's first trace costs about 0.9 s (torch's exporter imports ``onnx``, whose ``ml_dtypes`` takes 0.6 s
to load), about what 500 decisions save: a rollout worker's agent acts through torch for its first
``DECISIONS_BEFORE_TRACE`` decisions, so a short training job never pays for the trace. An evaluation task acts
lean from its first decision, so what an episode does never depends on what its process ran before.
"""

from __future__ import annotations

import copy
import io
import warnings

import numpy as np
import torch
from torch import nn

from urbanexp.agents.export import OPSET, flat_arrays, nest, observation_keys

TOLERANCE = 1e-5  # largest |onnx - torch| difference accepted on the example, per unit of the outputs' size
DECISIONS_BEFORE_TRACE = 500  # a rollout worker's torch decisions (rows) before its trace pays for itself
GRAPH_CACHE_SIZE = 8  # traced graphs a process keeps (an evaluation worker builds an agent per task)
_GRAPHS: dict[str, bytes] = {}  # structure key (see _structure) -> the traced graph


class _HeadValue(nn.Module):
    """The actor-critic's (action head, value) from the observation arrays in export.py's key order."""

    def __init__(self, model: nn.Module, keys: list[str]) -> None:
        super().__init__()
        self.model, self.keys = model, keys

    def forward(self, *arrays: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.model(nest(self.keys, arrays))


class OnnxActorCritic:
    """``model(observations)``'s two outputs from onnxruntime; ``load_weights`` once the model's weights changed
    (``stale``)."""

    def __init__(self, model: nn.Module, observation_space, example: dict) -> None:
        """``example``: a batch of observations to trace on and to check the session against."""
        import onnx

        self.keys = observation_keys(observation_space)
        self._module = _HeadValue(model, self.keys).eval()
        key = _structure(self._module, observation_space)
        if key not in _GRAPHS:
            _GRAPHS[key] = self._trace(example)
            while len(_GRAPHS) > GRAPH_CACHE_SIZE:
                _GRAPHS.pop(next(iter(_GRAPHS)))
        self._graph = onnx.load_from_string(_GRAPHS[key])
        self._example = example
        self.session = None
        # (owner's dict, name, tensor, its _version) of every weight as the session last read it; torch counts
        # in-place changes in _version
        self._slots: list[tuple[dict, str, torch.Tensor, int]] = []
        self._marked = False  # mark_stale was called since the session was built
        self.load_weights()

    def _trace(self, example: dict) -> bytes:
        arrays = flat_arrays(example, self.keys)
        buffer = io.BytesIO()
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.onnx.export(
                self._module,
                tuple(torch.as_tensor(a) for a in arrays),
                buffer,
                input_names=self.keys,
                output_names=["head", "value"],
                dynamic_axes={**{k: {0: "batch"} for k in self.keys}, "head": {0: "batch"}, "value": {0: "batch"}},
                opset_version=OPSET,
                dynamo=False,
                do_constant_folding=False,  # every weight stays an initializer named as in the state dict
            )
        return buffer.getvalue()

    def load_weights(self) -> None:
        """A session with the model's current weights (checked against torch on the example)."""
        import onnxruntime
        from onnx import ModelProto, numpy_helper

        tensors = {**dict(self._module.named_parameters()), **dict(self._module.named_buffers())}
        self._slots = [
            (owner, name, tensor, tensor._version)
            for m in self._module.modules()
            for owner in (m._parameters, m._buffers)
            for name, tensor in owner.items()
            if tensor is not None
        ]
        self._marked = False
        graph = ModelProto()
        graph.CopyFrom(self._graph)
        for init in graph.graph.initializer:
            init.CopyFrom(numpy_helper.from_array(tensors[init.name].detach().cpu().numpy(), init.name))
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = torch.get_num_threads()
        options.inter_op_num_threads = 1
        self.session = onnxruntime.InferenceSession(
            graph.SerializeToString(), options, providers=["CPUExecutionProvider"]
        )
        self._kept = [i.name for i in self.session.get_inputs()]
        self.check(self._example)

    @property
    def stale(self) -> bool:
        """Whether any weight changed since the session was built: in place (``load_state_dict``, a non-fused
        optimizer step), replaced (``load_state_dict(assign=True)``, a new parameter or buffer assigned) or
        reported by ``mark_stale`` (torch's fused Adam changes weights without counting it in ``_version``).

        It reads the slots the session was built from, not the module's tree again (walking it cost more than
        onnxruntime's decision).
        """
        return self._marked or any(owner.get(name) is not t or t._version != v for owner, name, t, v in self._slots)

    def mark_stale(self) -> None:
        """The weights changed in a way torch does not count (a fused optimizer step): rebuild before acting."""
        self._marked = True  # until load_weights

    def check(self, observations: dict) -> float:
        """The largest difference from torch on ``observations`` over the outputs' size (at least 1); raises
        ValueError above TOLERANCE."""
        with torch.inference_mode():
            expected = self._module(*(torch.as_tensor(a) for a in flat_arrays(observations, self.keys)))
        got = self(observations)
        error = max(
            float((g - e).abs().max()) / max(1.0, float(e.abs().max())) for g, e in zip(got, expected, strict=True)
        )
        if not error <= TOLERANCE:
            raise ValueError(f"the ONNX actor-critic differs from torch by {error:.1e} (> {TOLERANCE:.0e})")
        return error

    def __call__(self, observations: dict) -> tuple[torch.Tensor, torch.Tensor]:
        arrays = dict(zip(self.keys, flat_arrays(observations, self.keys), strict=True))
        head, value = self.session.run(None, {k: arrays[k] for k in self._kept})
        return torch.from_numpy(np.asarray(head)), torch.from_numpy(np.asarray(value))


def _structure(module: nn.Module, observation_space) -> str:
    """What a trace depends on: the modules (their repr names every layer and size), the parameter shapes and
    the observation space. A graph reused for another model that shares it is still checked against torch."""
    shapes = [(n, tuple(t.shape), str(t.dtype)) for n, t in module.state_dict().items()]
    return repr((type(module.model).__qualname__, repr(module), shapes, repr(observation_space)))


def example_batch(observation_space) -> dict:
    """Two seeded samples of the space: the same example in every process, to trace on and check with."""
    from urbanexp.agents.base import stack_observations

    space = copy.deepcopy(observation_space)
    space.seed(0)
    return stack_observations([space.sample() for _ in range(2)])


def try_onnx(model: nn.Module, observation_space, name: str) -> OnnxActorCritic | None:
    """The onnxruntime path for ``model``, or None (with one warning) where it cannot be traced or does not
    match torch: the agent then acts through torch, as before."""
    try:
        return OnnxActorCritic(model, observation_space, example_batch(observation_space))
    except Exception as error:  # any tracing failure leaves acting on torch
        warnings.warn(f"agent '{name}' acts through torch: its ONNX trace failed ({error})", stacklevel=2)
        return None


def reload_or_none(lean: OnnxActorCritic, name: str) -> OnnxActorCritic | None:
    """``lean`` with the model's new weights, or None (with one warning) if the session no longer matches torch."""
    try:
        lean.load_weights()
        return lean
    except Exception as error:  # a mismatch on new weights leaves acting on torch, it never stops a worker
        warnings.warn(f"agent '{name}' acts through torch from now on ({error})", stacklevel=2)
        return None
