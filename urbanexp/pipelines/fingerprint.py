"""The installation's fingerprint (platform/fingerprint.py says what each part means), measured once per process.

The probe is fixed: town-grid with its defaults, reset with PROBE_SEED and driven PROBE_STEPS steps at a
constant action; ppo-gnn's multimodal encoder is built from a fixed torch seed and run forward and backward on
the probe's observations. Neither touches the global random state of the process (torch's is forked).
"""

from __future__ import annotations

import hashlib
import os
from functools import lru_cache

import numpy as np

from urbanexp.platform import fingerprint as fp
from urbanexp.platform.numerics import ONEDNN_ISA_VARIABLE

PROBE_SCENARIO = "town-grid"
PROBE_SEED = 0
PROBE_STEPS = 8
PROBE_ACTION = (0.5, 0.05)  # [acceleration, steering] in the env's normalized action space


@lru_cache(maxsize=1)
def installation_fingerprint() -> dict[str, str]:
    """The fingerprint tags every run carries (TAG_SENSORS, TAG_COMPUTE, TAG_PACKAGES and TAG_FINGERPRINT)."""
    space, observations = _probe()
    digests = " ".join(fp.observation_digest(o) for o in observations)
    sensors = hashlib.sha256(digests.encode()).hexdigest()[: fp.FINGERPRINT_CHARS]
    compute, label = _compute_digest(space, observations)
    packages = fp.package_versions()
    return {
        fp.TAG_SENSORS: sensors,
        fp.TAG_COMPUTE: f"{compute} ({label})",
        fp.TAG_PACKAGES: packages,
        # the arithmetic's bits, not how it was set up: an AVX2 CPU and a capped AVX-512 one compute alike
        fp.TAG_FINGERPRINT: fp.installation_digest(sensors, compute, packages),
    }


def _probe():
    """The probe env's observation space and its observations, the reset's first."""
    from urbanexp.envs import make_env

    env = make_env(PROBE_SCENARIO)
    try:
        obs, _ = env.reset(seed=PROBE_SEED)
        out = [obs]
        for _ in range(PROBE_STEPS):
            obs, _, terminated, truncated, _ = env.step(np.asarray(PROBE_ACTION, dtype=np.float32))
            out.append(obs)
            if terminated or truncated:
                break
        return env.observation_space, out
    finally:
        env.close()


def _compute_digest(space, observations: list[dict]) -> tuple[str, str]:
    """The exact bits of the encoder's features and gradients on the probe, digested, and a label of what shapes
    them (torch's CPU capability, the oneDNN cap, the threads). The bits differ between CPUs whose oneDNN
    convolution kernels differ (AVX2 against AVX-512 without the cap: docs/learning.md) and between thread
    counts."""
    import torch

    from urbanexp.agents.base import stack_observations
    from urbanexp.agents.networks import MultimodalEncoder, to_tensors

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(PROBE_SEED)
        encoder = MultimodalEncoder(space)
        features = encoder(to_tensors(stack_observations(observations), torch.device("cpu")))
        features.square().mean().backward()
    h = hashlib.sha256(features.detach().numpy().tobytes())
    for p in encoder.parameters():
        h.update(p.grad.numpy().tobytes())
    isa = os.environ.get(ONEDNN_ISA_VARIABLE, "unset")  # platform/numerics.py: the convolutions' kernels
    threads = torch.get_num_threads()  # the learner's: a reduction over other threads rounds otherwise too
    label = f"torch cpu {torch.backends.cpu.get_cpu_capability()}, {ONEDNN_ISA_VARIABLE}={isa}, {threads} threads"
    return h.hexdigest()[: fp.FINGERPRINT_CHARS], label
