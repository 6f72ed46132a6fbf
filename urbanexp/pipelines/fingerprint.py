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
    compute = _compute_digest(space, observations)
    packages = fp.package_versions()
    return {
        fp.TAG_SENSORS: sensors,
        fp.TAG_COMPUTE: compute,
        fp.TAG_PACKAGES: packages,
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


def _compute_digest(space, observations: list[dict]) -> str:
    """``"<digest> (torch cpu AVX512)"``: the exact bits of the encoder's features and gradients on the probe. They
    differ between CPUs whose oneDNN convolution kernels differ (AVX2 against AVX-512: docs/learning.md)."""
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
    isa = os.environ.get("ONEDNN_MAX_CPU_ISA")  # oneDNN's kernels (the convolutions) capped by the user
    capped = f", oneDNN at most {isa}" if isa else ""
    return f"{h.hexdigest()[: fp.FINGERPRINT_CHARS]} (torch cpu {torch.backends.cpu.get_cpu_capability()}{capped})"
