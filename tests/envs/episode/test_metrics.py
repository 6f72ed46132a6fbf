import numpy as np
import pytest

from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.envs.config import VehicleModelConfig
from urbanexp.envs.episode.metrics import G, TractionEnergy, min_time_to_collision


def run_constant(params, action=(0.0, 0.0), seed=4):
    env = make_env(ScenarioSpec("straight-road", params))
    env.reset(seed=seed)
    while True:
        _, _, terminated, truncated, info = env.step(np.array(action, dtype=np.float32))
        if terminated or truncated:
            return env.unwrapped, info


def test_constant_speed_on_a_straight_gives_path_length_v_times_t():
    env, info = run_constant({"initial_heading_noise": 0.0, "initial_speed": 8.0})
    m = info["episode_metrics"]
    assert info["termination"] == "success" and m["success"] == 1.0
    assert m["path_length"] == pytest.approx(8.0 * m["completion_time"], rel=1e-6)
    assert m["steps"] == pytest.approx(m["completion_time"] * 5)  # 5 Hz policy
    assert m["mean_abs_jerk"] == pytest.approx(0.0, abs=1e-9)
    assert m["peak_lateral_acceleration"] == pytest.approx(0.0, abs=1e-9)
    assert m["collisions"] == 0 and m["off_road_time"] == 0 and m["wrong_way_time"] == 0
    model = VehicleModelConfig()
    resistive = (
        model.mass * G * model.rolling_resistance
        + 0.5 * model.air_density * model.drag_coefficient * model.frontal_area * 8.0**2
    )
    expected_kj = resistive * m["path_length"] / model.drivetrain_efficiency / 1000
    assert m["energy"] == pytest.approx(expected_kj, rel=1e-6)
    assert m["route_completion"] == pytest.approx(1.0, abs=0.05)


def test_speeding_is_timed():
    _, info = run_constant({"initial_heading_noise": 0.0, "initial_speed": 16.0})  # limit 13.9 m/s
    m = info["episode_metrics"]
    assert m["speeding_time"] == pytest.approx(m["completion_time"])


def _drive(energy: TractionEnergy, v: float, acceleration: float, seconds: float, dt: float = 0.2) -> float:
    for _ in range(round(seconds / dt)):
        energy.add(v, v + acceleration * dt, acceleration, dt)
        v += acceleration * dt
    return v


def test_an_accelerate_then_brake_drive_pays_traction_less_the_regenerated_share():
    model = VehicleModelConfig(rolling_resistance=0.0, drag_coefficient=0.0)
    energy = TractionEnergy(model)
    v = _drive(energy, 0.0, 2.0, 5.0)  # 0 -> 10 m/s
    kinetic = 0.5 * model.mass * v**2
    assert energy.traction_work_j == pytest.approx(kinetic) and energy.recovered_j == 0.0
    assert _drive(energy, v, -2.0, 5.0) == pytest.approx(0.0, abs=1e-9)  # 10 -> 0 m/s
    assert energy.drawn_j == pytest.approx(kinetic / model.drivetrain_efficiency)
    assert energy.recovered_j == pytest.approx(kinetic * model.regenerative_share)
    assert energy.joules == pytest.approx(kinetic * (1 / model.drivetrain_efficiency - model.regenerative_share))


def test_braking_recovers_no_more_than_traction_put_in():
    model = VehicleModelConfig(rolling_resistance=0.0, drag_coefficient=0.0)
    energy = TractionEnergy(model)
    _drive(energy, 10.0, -2.0, 5.0)  # the start speed braked away: nothing of it was drawn from the battery
    assert energy.joules == pytest.approx(0.0, abs=1e-6) and energy.recovered_j == pytest.approx(0.0, abs=1e-6)
    energy.add(0.0, 3.0, 15.0, 0.2)  # a short push, then a crash stops the car at once
    energy.add(3.0, 0.0, -150.0, 0.02)
    assert energy.recovered_j == pytest.approx(model.regenerative_share * energy.traction_work_j)
    assert energy.joules > 0.0


def test_time_to_collision_of_a_closing_vehicle():
    ttc = min_time_to_collision(np.zeros(2), np.array([10.0, 0.0]), np.array([[25.0, 0.0]]), np.array([[0.0, 0.0]]))
    assert ttc == pytest.approx((25.0 - 5.0) / 10.0)
    assert min_time_to_collision(np.zeros(2), np.zeros(2), np.array([[25.0, 0.0]]), np.array([[5.0, 0.0]])) == np.inf


def test_leaving_the_road_ends_the_episode():
    _, info = run_constant({"initial_heading_noise": 0.0}, action=(0.5, 1.0))
    assert info["termination"] in ("off_road", "off_route")
    assert info["episode_metrics"]["success"] == 0.0


def test_same_seed_same_episode_and_other_seeds_differ():
    def episode(seed):
        env = make_env(ScenarioSpec("town-grid", {"duration": 12.0}))
        env.reset(seed=seed)
        rng = np.random.default_rng(0)
        while True:
            _, _, te, tr, info = env.step(rng.uniform(-0.2, 0.6, 2).astype(np.float32))
            if te or tr:
                metrics = {k: v for k, v in info["episode_metrics"].items() if v == v}  # NaN KPIs never compare equal
                return metrics, [v.position.tolist() for v in env.unwrapped.road.vehicles]

    first, again, other = episode(11), episode(11), episode(12)
    assert first == again
    assert first != other


def test_a_re_plan_from_the_oncoming_lanes_credits_no_more_of_the_route_than_was_driven():
    # Route 32 of town-grid ends on the start road's other carriageway, 700 m round the block; steering across the
    # centre line re-plans from there, a few metres from the goal (the plan's remaining length credited 0.98).
    env = make_env(ScenarioSpec("town-grid", {"traffic_density": 0.0, "initial_heading_noise": 0.0}))
    env.reset(seed=32)
    for t in range(60):
        _, _, terminated, truncated, info = env.step(np.array([0.5, -0.6 if t < 5 else 0.0]))
        if terminated or truncated:
            break
    m = info["episode_metrics"]
    assert info["termination"] == "off_road" and m["reroutes"] == 1
    assert m["route_completion"] == pytest.approx(m["path_length"] / m["route_length"]) and m["route_completion"] < 0.05
