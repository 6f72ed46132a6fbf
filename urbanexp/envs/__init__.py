"""Urban scenarios on highway-env: towns, traffic, sensors, metrics, and their Gymnasium ids."""

from urbanexp.envs.scenarios import GYM_IDS, SCENARIOS, ScenarioSpec, make_env, register_gym_ids

register_gym_ids()

__all__ = ["GYM_IDS", "SCENARIOS", "ScenarioSpec", "make_env", "register_gym_ids"]
