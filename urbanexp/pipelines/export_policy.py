"""``urbanexp export-policy``: a training run's final checkpoint to an ONNX deterministic actor."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

from urbanexp.agents import load_agent
from urbanexp.agents.base import stack_observations
from urbanexp.agents.export import export_onnx
from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.pipelines.train import CHECKPOINT
from urbanexp.platform.errors import StoreError, UrbanexpError
from urbanexp.platform.integrity import ArtifactChangedError
from urbanexp.platform.tracking import Tracker, find_policy_run

RECORDED_STEPS = 64  # observations recorded in the run's own scenario to check the export against torch


def export_policy(run_id: str, out: str | Path, tracking_uri: str | None = None, seed: int = 0) -> tuple[Path, float]:
    """Export the final checkpoint of training run ``run_id``; returns the file and the largest |onnx - torch|
    action difference on observations recorded by driving the policy in the run's scenario."""
    from mlflow.exceptions import MlflowException

    tracker = Tracker(tracking_uri)
    find_policy_run(tracker.client, run_id, tracker.uri)
    with tempfile.TemporaryDirectory(prefix="urbanexp-export-") as tmp:
        try:
            checkpoint = tracker.download(run_id, f"checkpoint/{CHECKPOINT}", tmp)
            config = json.loads(Path(tracker.download(run_id, "config.json", tmp)).read_text())
        except ArtifactChangedError:
            raise
        except (MlflowException, OSError, StoreError):  # no checkpoint was ever logged, or it was deleted
            raise UrbanexpError(
                f"run '{run_id}' has no checkpoint/{CHECKPOINT}; pass the run id of a finished training job"
            ) from None
        agent = load_agent(checkpoint)
    env = make_env(ScenarioSpec(config["scenario"]["name"], config["scenario"]["params"]))
    observations = []
    obs, info = env.reset(seed=seed)
    agent.on_episode_start(0, info)
    for _ in range(RECORDED_STEPS):
        observations.append(obs)
        action = agent.act(stack_observations([obs]), deterministic=True).actions[0]
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            obs, info = env.reset(seed=seed + len(observations))
            agent.on_episode_start(0, info)
    error = export_onnx(agent, out, stack_observations(observations))
    return Path(out), error
