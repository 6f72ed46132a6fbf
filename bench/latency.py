"""Per-decision latency of ppo-gnn's deterministic actor at batch 1 on one thread: torch beside ONNX Runtime.

Both run the same weights (a checkpoint with ``--checkpoint``, else a freshly built ppo-gnn: the same
architecture and input sizes) on the same observations recorded in town-grid with every sensor on.
The torch figure is the actor alone under ``torch.inference_mode`` (not the whole ``Agent.act``, which also
samples and computes values); the ONNX figure is the exported graph in onnxruntime. ``--json`` prints one
object with ``torch_ms``, ``onnx_ms`` and ``ratio`` (torch over onnx).

Usage: python bench/latency.py [--checkpoint checkpoint.pt] [--repeats 500] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from urbanexp.agents import AgentSpec, build_agent, load_agent  # noqa: E402
from urbanexp.agents.base import stack_observations  # noqa: E402
from urbanexp.agents.export import (  # noqa: E402
    actor_module,
    export_onnx,
    flat_arrays,
    observation_keys,
    session_inputs,
)
from urbanexp.envs import make_env  # noqa: E402


def recorded_observations(env, steps: int, seed: int = 0) -> list[dict]:
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = []
    for _ in range(steps):
        out.append(obs)
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            obs, _ = env.reset(seed=seed + len(out))
    return out


def per_call_ms(fn, inputs: list, repeats: int) -> float:
    """Median milliseconds of ``fn(x)`` over ``repeats`` calls cycling through ``inputs`` (after a warm-up)."""
    for x in inputs[:10]:
        fn(x)
    times = []
    for i in range(repeats):
        x = inputs[i % len(inputs)]
        t0 = time.perf_counter()
        fn(x)
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1000.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", help="an agent checkpoint (checkpoint.pt); default: a fresh ppo-gnn")
    parser.add_argument("--repeats", type=int, default=500)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    import onnxruntime

    torch.set_num_threads(1)
    env = make_env("town-grid")
    agent = (
        load_agent(args.checkpoint)
        if args.checkpoint
        else build_agent(AgentSpec("ppo-gnn"), env.observation_space, env.action_space)
    )
    observations = recorded_observations(env, 64)
    keys = observation_keys(agent.observation_space)
    singles = [flat_arrays(stack_observations([o]), keys) for o in observations]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "policy.onnx"
        error = export_onnx(agent, path, stack_observations(observations))
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = options.inter_op_num_threads = 1
        session = onnxruntime.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    module = actor_module(agent)
    tensors = [[torch.as_tensor(a) for a in arrays] for arrays in singles]

    def torch_call(xs):
        with torch.inference_mode():
            return module(*xs)

    torch_ms = per_call_ms(torch_call, tensors, args.repeats)
    onnx_ms = per_call_ms(lambda xs: session.run(["action"], session_inputs(session, keys, xs)), singles, args.repeats)
    result = {"torch_ms": torch_ms, "onnx_ms": onnx_ms, "ratio": torch_ms / onnx_ms, "max_abs_error": error}
    if args.json:
        print(json.dumps(result))
    else:
        print(
            f"batch 1, one thread: torch {torch_ms:.3f} ms, onnx {onnx_ms:.3f} ms per decision "
            f"(torch/onnx x{torch_ms / onnx_ms:.2f}); max |onnx - torch| {error:.1e}"
        )


if __name__ == "__main__":
    main()
