"""A second learner process for ppo-gnn's update: the encoder's forward and backward of half of each minibatch.

On a CPU the encoder's many small operations use a second thread poorly (two threads run a 64-sample
minibatch's forward and backward only about 20% faster than one), while two processes of one thread each,
every one on half of the minibatch, run it nearly twice as fast. ``PPOConfig.learner_processes: 2`` starts
this helper: a spawned process holding the encoder, whose parameters live in shared memory, so the
optimizer's in-place steps in the learner are the helper's too. Per minibatch:

1. the learner sends the indices of the minibatch's second half; both encode their half;
2. the learner joins the features and computes the whole minibatch's loss exactly as one process would
   (advantage normalization, auxiliary heads and critic over all of it), then backpropagates to the heads
   and to the features only;
3. the helper backpropagates its half's feature gradients through its encoder while the learner does its
   own half; the learner adds the helper's parameter gradients to its own, clips and steps.

The gradient is the one-process gradient up to the order of float additions. If the helper dies, the
learner logs it and goes on in one process. Messages are tiny (an opcode and a row count) over a pipe;
indices, features and gradients go through preallocated shared tensors.
"""

from __future__ import annotations

import logging
import multiprocessing.connection
import weakref
from collections.abc import Callable

import torch
import torch.multiprocessing as mp
from torch import nn

from urbanexp.agents.base import index_observations

log = logging.getLogger(__name__)

READY_TIMEOUT_S = 120.0  # the spawned process imports torch and urbanexp's networks before it answers
STEP_TIMEOUT_S = 60.0  # one half-minibatch forward or backward takes milliseconds; this only catches a hang


class HelperGone(RuntimeError):
    """The helper process exited, hung or answered out of turn; the learner goes on without it."""


def _flat_slices(params: list[nn.Parameter]) -> list[tuple[int, int]]:
    out, start = [], 0
    for p in params:
        out.append((start, start + p.numel()))
        start += p.numel()
    return out


def _serve(conn: multiprocessing.connection.Connection, encoder: nn.Module, buffers: dict) -> None:
    """The helper's loop: ("batch", obs) stores a batch, ("forward", n) encodes rows ``index[:n]`` of it,
    ("backward", n) backpropagates ``feature_grads[:n]`` into ``grads``; EOF or ("close",) ends it."""
    torch.set_num_threads(1)
    params = list(encoder.parameters())
    slices = _flat_slices(params)
    obs, features = None, None
    conn.send("ready")
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        kind = message[0]
        if kind == "close":
            return
        if kind == "batch":
            obs = message[1]
        elif kind == "forward":
            features = encoder(index_observations(obs, buffers["index"][: message[1]]))
            buffers["features"][: message[1]].copy_(features.detach())
        elif kind == "backward":
            grads = torch.autograd.grad(features, params, buffers["feature_grads"][: message[1]], allow_unused=True)
            for g, (a, b) in zip(grads, slices, strict=True):
                if g is None:
                    buffers["grads"][a:b].zero_()
                else:
                    buffers["grads"][a:b].copy_(g.reshape(-1))
            features = None
        conn.send(kind)


class EncoderHelper:
    """The learner's side of the helper process for ``encoder`` (whose parameters it moves to shared memory)."""

    def __init__(self, encoder: nn.Module, max_rows: int) -> None:
        encoder.share_memory()
        self.encoder = encoder
        self.params = list(encoder.parameters())
        self.slices = _flat_slices(self.params)
        self.max_rows = max_rows
        width = encoder.out_features
        self.buffers = {
            "index": torch.zeros(max_rows, dtype=torch.long).share_memory_(),
            "features": torch.zeros(max_rows, width).share_memory_(),
            "feature_grads": torch.zeros(max_rows, width).share_memory_(),
            "grads": torch.zeros(sum(p.numel() for p in self.params)).share_memory_(),
        }
        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(
            target=_serve, args=(child, encoder, self.buffers), daemon=True, name="urbanexp-learner-helper"
        )
        self.process.start()
        child.close()
        self._ready = False
        self._batch: dict | None = None  # the shared copy of the batch the helper holds
        self._finalizer = weakref.finalize(self, _close, self.conn, self.process)

    def _expect(self, reply: str, timeout: float = STEP_TIMEOUT_S) -> None:
        try:
            if not self.conn.poll(timeout):
                raise HelperGone(f"the learner helper did not answer within {timeout:.0f} s")
            got = self.conn.recv()
        except (EOFError, OSError) as exc:
            raise HelperGone(f"the learner helper exited (exit code {self.process.exitcode})") from exc
        if got != reply:
            raise HelperGone(f"the learner helper answered {got!r} where {reply!r} was due")

    def _send(self, *message) -> None:
        try:
            self.conn.send(message)
        except (BrokenPipeError, OSError) as exc:
            raise HelperGone(f"the learner helper exited (exit code {self.process.exitcode})") from exc

    def share_batch(self, b_obs: dict) -> None:
        """Hand the helper this update's observations (copied into shared tensors, reused while shapes hold)."""
        if not self._ready:
            self._expect("ready", READY_TIMEOUT_S)
            self._ready = True
        if self._batch is not None and _same_shapes(self._batch, b_obs):
            _copy_into(self._batch, b_obs)
            return
        try:
            self._batch = _map(b_obs, lambda t: t.clone().share_memory_())
        except RuntimeError as exc:  # shared memory full (a container's small /dev/shm)
            raise HelperGone(f"no shared memory for the batch ({exc})") from exc
        self._send("batch", self._batch)
        self._expect("batch")

    def split_features(self, b_obs: dict, mb: torch.Tensor) -> tuple[torch.Tensor, Callable[[], None]]:
        """Features of minibatch ``mb`` (its first half encoded here, the second in the helper) and the function
        to call after ``loss.backward()``: it finishes both halves' encoder backward and sums the gradients."""
        half = len(mb) // 2
        rest = len(mb) - half
        if rest > self.max_rows:
            raise HelperGone(f"a minibatch half of {rest} rows exceeds the helper's {self.max_rows}")
        self.buffers["index"][:rest].copy_(mb[half:])
        self._send("forward", rest)
        own = self.encoder(index_observations(b_obs, mb[:half]))
        self._expect("forward")
        own_leaf = own.detach().requires_grad_()
        theirs_leaf = self.buffers["features"][:rest].clone().requires_grad_()
        features = torch.cat([own_leaf, theirs_leaf])

        def backward() -> None:
            theirs = theirs_leaf.grad if theirs_leaf.grad is not None else torch.zeros_like(theirs_leaf)
            self.buffers["feature_grads"][:rest].copy_(theirs)
            self._send("backward", rest)
            if own_leaf.grad is not None:
                own.backward(own_leaf.grad)
            self._expect("backward")
            grads = self.buffers["grads"]
            for p, (a, b) in zip(self.params, self.slices, strict=True):
                g = grads[a:b].view_as(p)
                if p.grad is None:
                    p.grad = g.clone()
                else:
                    p.grad.add_(g)

        return features, backward

    def close(self) -> None:
        self._finalizer()


def _close(conn, process) -> None:
    try:
        conn.send(("close",))
    except (BrokenPipeError, OSError):
        pass
    process.join(timeout=5.0)
    if process.is_alive():
        process.kill()
    conn.close()


def _map(obs: dict, fn) -> dict:
    return {k: _map(v, fn) if isinstance(v, dict) else fn(v) for k, v in obs.items()}


def _same_shapes(a: dict, b: dict) -> bool:
    if a.keys() != b.keys():
        return False
    return all(
        _same_shapes(a[k], b[k])
        if isinstance(a[k], dict)
        else (not isinstance(b[k], dict) and a[k].shape == b[k].shape and a[k].dtype == b[k].dtype)
        for k in a
    )


def _copy_into(target: dict, source: dict) -> None:
    for k, v in source.items():
        if isinstance(v, dict):
            _copy_into(target[k], v)
        else:
            target[k].copy_(v)
