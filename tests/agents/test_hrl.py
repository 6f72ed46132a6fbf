"""hrl: each option does what it names, the high level holds an option for k steps, and the option
segments carry the discounted reward sum the high level learns from."""

import numpy as np
import pytest

from urbanexp.agents import AgentSpec, build_agent
from urbanexp.agents.base import stack_observations
from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.pipelines.rollout import RolloutLoop, collect
from urbanexp.platform import observations as schema

STEPS = 30  # policy steps (6 s) per scripted drive


def drive(scenario, option, seed, steps=STEPS):
    """Drive ``scenario`` with the one-option hrl agent; per step (speed [m/s], world position [m]) and
    the env's final info."""
    env = make_env(scenario)
    tel = schema.telemetry_layout_for(env.observation_space["telemetry"].shape[0])
    agent = build_agent(AgentSpec("hrl", {"options": [option]}), env.observation_space, env.action_space)
    obs, info = env.reset(seed=seed)
    agent.on_episode_start(0, info)
    trace = []
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(agent.act(stack_observations([obs]), True).actions[0])
        t = obs["telemetry"]
        trace.append((t[tel.index("speed")], t[tel.index("x")], t[tel.index("y")]))
        if terminated or truncated:
            break
    return np.array(trace), info, env.unwrapped.vehicle.lane_index[2], agent


def left_offset(trace):
    """Sideways displacement [m] from the first position to the last, positive counter-clockwise (left) of
    the final direction of travel (the lane's: the ego starts askew)."""
    start, end = trace[0, 1:], trace[-1, 1:]
    direction = trace[-1, 1:] - trace[-2, 1:]
    direction /= np.linalg.norm(direction)
    rel = end - start
    return direction[0] * rel[1] - direction[1] * rel[0]


# straight-road seeds whose ego starts in the right (0) and in the left (1) of the two lanes.
RIGHT_LANE, LEFT_LANE = 1, 0


def test_follow_keeps_its_lane_at_the_cruise_speed_and_follow_slow_at_the_slow_one():
    fast, _, lane, agent = drive("straight-road", "follow", RIGHT_LANE)
    slow, _, _, _ = drive("straight-road", "follow-slow", RIGHT_LANE)
    cruise = agent.config.controller.planner.cruise_speed
    assert lane == 0 and abs(left_offset(fast)) < 0.3
    assert fast[-1, 0] > 0.85 * cruise
    assert abs(slow[-1, 0] - agent.config.controller.slow_speed) < 0.5


@pytest.mark.parametrize(
    ("option", "seed", "side", "lane"), [("lane-left", RIGHT_LANE, 1, 1), ("lane-right", LEFT_LANE, -1, 0)]
)
def test_lane_changes_move_one_lane_over_to_their_side(option, seed, side, lane):
    trace, _, ended_in, agent = drive("straight-road", option, seed)
    width = agent.config.controller.lane_width
    assert ended_in == lane and abs(left_offset(trace) - side * width) < 0.5


def test_a_lane_change_into_no_lane_stays_in_the_lane():
    trace, _, ended_in, _ = drive("straight-road", "lane-right", RIGHT_LANE)
    assert ended_in == 0 and abs(left_offset(trace)) < 0.3


def test_stop_brakes_to_a_standstill_without_reversing():
    trace, _, _, _ = drive("straight-road", "stop", RIGHT_LANE)
    assert trace[-1, 0] < 0.05 and trace[:, 0].min() > -0.05


def test_turn_takes_the_route_s_turn_slowly_where_follow_does_not():
    scenario = ScenarioSpec("t-junction", {"traffic_density": 0.0, "min_route_turns": 1})

    def through_the_turn(option):
        trace, info, _, agent = drive(scenario, option, seed=0, steps=200)
        plan = agent.controller.planner._plans[0]
        s = [plan.s[np.argmin(((plan.path - p) ** 2).sum(1))] for p in trace[:, 1:]]
        in_turn = [v for v, here in zip(trace[:, 0], s, strict=True) if any(a <= here <= b for a, b in plan.turn_s)]
        return info["termination"], max(in_turn), agent.config.controller.planner.turn_speed

    ended, fastest, turn_speed = through_the_turn("turn")
    assert ended == "success" and fastest < turn_speed + 1.0
    _, fastest_following, _ = through_the_turn("follow")
    assert fastest_following > turn_speed + 2.0


@pytest.fixture(scope="module")
def envs():
    return [make_env("town-grid") for _ in range(2)]


def test_the_high_level_holds_each_option_for_k_steps(envs):
    k = 4
    agent = build_agent(AgentSpec("hrl", {"option_steps": k}), envs[0].observation_space, envs[0].action_space, seed=0)
    rollout, finished = collect(RolloutLoop(envs, agent, iter(range(100))), 3 * k)
    assert not finished  # no episode ended, so decisions fall every k steps
    decision, option = rollout.extras["decision"], rollout.extras["option"]
    assert np.array_equal(np.flatnonzero(decision[:, 0]), [0, k, 2 * k])
    assert np.array_equal(np.flatnonzero(decision[:, 1]), [0, k, 2 * k])
    for start in (0, k, 2 * k):
        assert (option[start : start + k] == option[start]).all()
    assert len(np.unique(option)) > 1  # sampled, not stuck on one


def test_option_segments_sum_the_discounted_rewards_of_each_option(envs):
    agent = build_agent(
        AgentSpec("hrl", {"option_steps": 3, "normalize_returns": False, "gamma": 0.5}),
        envs[0].observation_space,
        envs[0].action_space,
    )
    rollout, _ = collect(RolloutLoop(envs[:1], agent, iter(range(100))), 7)
    rollout.rewards[:, 0] = [1.0, 2.0, 4.0, 8.0, 0.0, 0.0, 16.0]
    rollout.terminated[:] = False
    rollout.terminated[4, 0] = True  # the second option ends early, at the episode's end
    rollout.extras["decision"][:, 0] = [1, 0, 0, 1, 0, 1, 0]
    rollout.extras["value"][:, 0] = [0.0, 0, 0, 0.0, 0, 3.0, 0]
    seg = agent.option_segments(rollout)
    assert list(seg["t"]) == [0, 3, 5]
    assert np.allclose(seg["reward"], [1 + 0.5 * 2 + 0.25 * 4, 8.0, 0.0 + 0.5 * 16])
    assert np.allclose(seg["discount"], [0.125, 0.25, 0.25])
    assert list(seg["continues"]) == [True, False, False]
    assert seg["next_value"][0] == 0.0 and seg["next_value"][1] == 0.0  # V of the next decision (0 here); terminal
    last = agent._values(rollout.last_observations)[0]
    assert np.isclose(seg["next_value"][2], last)  # the rollout ends mid-option: V(last observation)
