"""Progress is a potential of the state: re-planning, U-turns and wrong-way entries cannot be farmed."""

import numpy as np
import pytest

from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.envs.config import RewardConfig
from urbanexp.envs.episode.reward import jerk, reward_terms, weighted_reward
from urbanexp.envs.sim.vehicles import EgoVehicle

EMPTY = {"traffic_density": 0.0, "initial_heading_noise": 0.0}


def _bound(env) -> float:
    """The largest efficiency term a step can pay without arriving: one step at top speed (1 % slack for the
    simulation sub-steps, which integrate the speed before it is capped)."""
    sc = env.unwrapped.scenario
    return 1.01 * EgoVehicle.MAX_SPEED / sc.town.speed_limit


def _drive(env, action, steps):
    for _ in range(steps):
        _, _, term, trunc, info = env.step(np.asarray(action, dtype=float))
        yield info
        if term or trunc:
            return


def test_straight_drive_pays_progress_that_adds_up_to_the_distance_driven():
    env = make_env(ScenarioSpec("straight-road", {"initial_heading_noise": 0.0}))
    env.reset(seed=0)
    ego = env.unwrapped.vehicle
    start = ego.position.copy()
    scale = env.unwrapped.scenario.town.speed_limit * env.unwrapped.dt
    infos = list(_drive(env, [0.5, 0.0], 10))
    paid = sum(i["rewards"]["efficiency"] for i in infos) * scale
    assert len(infos) == 10 and not any(i["illegal_turn"] for i in infos)
    assert paid == pytest.approx(np.linalg.norm(ego.position - start), rel=0.05)


def test_a_re_route_jumps_the_plan_but_not_the_progress_paid():
    env = make_env(ScenarioSpec("town-grid", EMPTY))
    env.reset(seed=2)  # this route turns at the first junction; driving straight on re-plans
    infos = list(_drive(env, [0.3, 0.0], 120))
    assert env.unwrapped.reroutes >= 1
    assert max(abs(i["route_progress"]) for i in infos) > 50.0  # what the old reward paid in one step
    assert max(abs(i["rewards"]["efficiency"]) for i in infos) <= _bound(env)


def test_a_u_turn_is_illegal_and_pays_no_progress():
    env = make_env(ScenarioSpec("town-grid", {**EMPTY, "initial_speed": 3.0}))
    env.reset(seed=0)
    infos = list(_drive(env, [0.0, -1.0], 40))  # full lock across the centre line, onto the opposite lanes
    assert any(i["illegal_turn"] for i in infos)
    assert max(abs(i["rewards"]["efficiency"]) for i in infos) <= _bound(env)

    env.reset(seed=0)
    list(_drive(env, [0.3, 0.0], 5))
    ego = env.unwrapped.vehicle
    ego.heading += np.pi  # a scripted turn on the spot: facing away from the goal
    infos = list(_drive(env, [0.3, 0.0], 5))
    assert all(i["rewards"]["efficiency"] <= 1e-9 for i in infos)  # driving away never pays


def test_reward_terms_are_named_and_jerk_has_one_definition():
    terms = reward_terms(
        RewardConfig(),
        progress_delta=2.78,
        progress_scale=2.78,
        arrived=False,
        failed=False,
        near_miss=False,
        steering_change=0.5,
        jerk=jerk(1.0, 0.0, 0.2),
        speed_ratio=1.1,
        wrong_way=True,
    )
    assert set(terms) == {"efficiency", "safety", "comfort", "legality"}
    assert terms["efficiency"] == pytest.approx(1.0)
    assert terms["comfort"] == pytest.approx(-(0.5 + 5.0 / 20.0))
    assert terms["legality"] == pytest.approx(-(0.1 + 1.0))
    assert jerk(1.0, None, 0.2) == 0.0


def test_a_yield_violation_costs_its_legality_once():
    step = dict(progress_delta=0.0, progress_scale=1.0, arrived=False, failed=False, near_miss=False)
    step.update(steering_change=0.0, jerk=0.0, speed_ratio=1.0, wrong_way=False)
    config = RewardConfig()
    forced = reward_terms(config, **step, yield_violation=True)
    assert forced["legality"] == -config.yield_violation == -5.0
    assert weighted_reward(config, forced) == pytest.approx(-0.5 * 5.0)
    assert reward_terms(config, **step)["legality"] == 0.0
    assert reward_terms(RewardConfig(shaping=False), **step, yield_violation=True)["legality"] == 0.0


def test_without_shaping_only_the_outcome_is_paid():
    env = make_env(ScenarioSpec("straight-road", {"initial_heading_noise": 0.0, "reward": {"shaping": False}}))
    env.reset(seed=0)
    infos = list(_drive(env, [0.5, 0.0], 200))
    assert infos[-1]["episode_metrics"]["success"] == 1.0  # straight on to the goal
    assert all(i["rewards"]["comfort"] == 0 and i["rewards"]["legality"] == 0 for i in infos)
    assert [i["rewards"]["efficiency"] for i in infos] == [0.0] * (len(infos) - 1) + [10.0]


def test_progress_at_limit_makes_speeding_a_loss_where_the_default_pays_for_it():
    step = dict(arrived=False, failed=False, near_miss=False, steering_change=0.0, jerk=0.0, wrong_way=False)

    def reward(config, ratio):  # a step at `ratio` times the limit, all of it progress along the route
        terms = reward_terms(config, progress_delta=ratio * 10.0, progress_scale=10.0, speed_ratio=ratio, **step)
        return weighted_reward(config, terms), terms["efficiency"]

    default, capped = RewardConfig(), RewardConfig(progress_at_limit=True)
    assert reward(default, 1.5) == pytest.approx((1.5 - 0.5 * 0.5, 1.5))  # faster pays more by default ...
    assert reward(default, 1.5)[0] > reward(default, 1.0)[0]
    assert reward(capped, 1.5) == pytest.approx((1.0 - 0.5 * 0.5, 1.0))  # ... and less with the cap
    assert reward(capped, 1.5)[0] < reward(capped, 1.0)[0] == pytest.approx(1.0)
    assert reward(capped, 0.5) == reward(default, 0.5)  # below the limit nothing changes


def test_progress_at_limit_reaches_the_env_from_scenario_params():
    env = make_env(ScenarioSpec("straight-road", {"reward": {"progress_at_limit": True}}))
    assert env.unwrapped.scenario.reward.progress_at_limit is True
