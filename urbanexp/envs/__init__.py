"""Urban scenarios on highway-env: towns, traffic, sensors, metrics, and their Gymnasium ids."""

from urbanexp.envs.scenarios import GYM_IDS, SCENARIOS, ScenarioSpec, make_env, register_gym_ids
from urbanexp.envs.wrappers import OBSERVATION_FORMS, FlatBox, FlattenGraph

register_gym_ids()

__all__ = [
    "GYM_IDS",
    "OBSERVATION_FORMS",
    "SCENARIOS",
    "FlatBox",
    "FlattenGraph",
    "ScenarioSpec",
    "make_env",
    "register_gym_ids",
]
