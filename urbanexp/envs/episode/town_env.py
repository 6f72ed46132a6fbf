"""The urban driving env: a highway-env ``AbstractEnv`` over a town, a sampled route and IDM traffic.

The base env's observation is an empty Dict; the sensor wrappers add ``lidar``, ``camera``,
``telemetry`` and ``graph`` from ``scene()``. Actions are [acceleration, steering] in [-1, 1].
An episode ends at the destination (success), on a collision, off the road, off the route, or at
the time limit (truncation); the last step's ``info["episode_metrics"]`` holds the metrics.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.envs.common.action import action_factory
from highway_env.envs.common.observation import ObservationType
from highway_env.road.regulation import RegulatedRoad

from urbanexp.envs.config import ScenarioConfig
from urbanexp.envs.episode.metrics import (
    EpisodeMetrics,
    complexity_index,
    describe_collision,
    layout_arms,
    min_time_to_collision,
)
from urbanexp.envs.episode.randomization import EpisodeSampler
from urbanexp.envs.episode.reward import jerk, reward_terms, weighted_reward
from urbanexp.envs.episode.right_of_way import JunctionEntries, conflict_map, route_lanes
from urbanexp.envs.episode.scene import Scene, build_scene
from urbanexp.envs.sim.fast_road import TownRoad
from urbanexp.envs.sim.lane_index import as_stock
from urbanexp.envs.sim.obstacles import place_obstacles, spawn_hazard
from urbanexp.envs.sim.traffic import TrafficManager
from urbanexp.envs.sim.vector_road import VectorTownRoad
from urbanexp.envs.sim.vehicles import EgoVehicle
from urbanexp.envs.sim.weather import friction
from urbanexp.envs.towns.builder import Town, lane_kilometres
from urbanexp.envs.towns.layouts import build_town
from urbanexp.envs.towns.route import GoalDistance, Route, reroute, road_successors, sample_route
from urbanexp.platform.geometry import heading, wrap_angle
from urbanexp.platform.records import CURRICULUM_LEVEL, env_context

SIMULATION_ROADS = {"fast": TownRoad, "vector": VectorTownRoad}  # simulation_core -> road class; "stock": highway-env's
WRONG_WAY_ANGLE = 2.0 * np.pi / 3.0  # [rad] heading error to the lane that counts as wrong-way


class _NoObservation(ObservationType):
    def space(self) -> spaces.Space:
        return spaces.Dict({})

    def observe(self) -> dict:
        return {}


class TownEnv(AbstractEnv):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(
        self,
        scenario: ScenarioConfig | None = None,
        render_mode: str | None = None,
        name: str = "custom",
        sampler: EpisodeSampler | None = None,
    ) -> None:
        """``scenario`` fixes the spaces and rates; with a ``sampler`` each episode draws its own town,
        traffic, weather and noise (domain randomization), else every episode uses ``scenario``."""
        self.scenario = scenario or ScenarioConfig()
        self.scenario_name = name
        self.sampler = sampler
        self.town: Town = build_town(self.scenario.town)
        self._scene: Scene | None = None
        self._successors_of: Town | None = None  # the town ``_successors`` (road_successors) was computed for
        super().__init__(
            config={
                "simulation_frequency": self.scenario.simulation_frequency,
                "policy_frequency": self.scenario.policy_frequency,
                "screen_width": 600,
                "screen_height": 600,
                "scaling": 2.5,
                "centering_position": [0.5, 0.5],
            },
            render_mode=render_mode,
        )

    def define_spaces(self) -> None:
        """Build the action type and both spaces; AbstractEnv.__init__ calls it once, ``reset`` never does.

        The sampler keeps the base scenario's action scale, so one ``ContinuousAction`` serves every
        episode; it acts on ``self.vehicle`` (its ``controlled_vehicle`` is left unset), the new ego.
        """
        sc = self.scenario
        self.action_type = action_factory(
            self,
            {
                "type": "ContinuousAction",
                "longitudinal": True,
                "lateral": True,
                "clip": True,
                "acceleration_range": (-sc.max_acceleration, sc.max_acceleration),
                "steering_range": (-sc.max_steering, sc.max_steering),
            },
        )
        self.observation_type = _NoObservation(self)
        self.observation_space = self.observation_type.space()
        self.action_space = self.action_type.space()

    @property
    def dt(self) -> float:
        """Policy step [s]."""
        return 1.0 / self.scenario.policy_frequency

    def _reset(self) -> None:
        if self.sampler is not None:
            self.scenario_name, self.scenario = self.sampler.sample(self.np_random)
            self.town = build_town(self.scenario.town)
        sc = self.scenario
        if sc.simulation_core in SIMULATION_ROADS:
            self.road = SIMULATION_ROADS[sc.simulation_core](network=self.town.network, np_random=self.np_random)
        else:
            self.road = RegulatedRoad(network=as_stock(self.town.network), np_random=self.np_random)
        self.route: Route = sample_route(
            self.town, self.np_random, sc.min_route_segments, sc.min_route_turns, self.scenario.town.lanes_per_direction
        )
        start = self.route.position_at(self.route.start_s)
        ahead = self.route.position_at(self.route.start_s + 1.0)
        direction = heading(ahead - start)
        direction += float(self.np_random.uniform(-1.0, 1.0)) * sc.initial_heading_noise
        ego = EgoVehicle(self.road, start, heading=direction, speed=sc.initial_speed)
        self.road.vehicles.append(ego)
        self.controlled_vehicles = [ego]
        self.obstacles_placed = place_obstacles(self.town, self.road, sc.obstacle_density, self.np_random, start)
        hazard = None
        if sc.hazard != "none":
            hazard = spawn_hazard(sc.hazard, sc.hazard_time, self.road, self.town, self.route, ego)
        self.hazard_placed = hazard.hazard if hazard is not None else "none"  # a cut-in needs a second lane
        self.friction = friction(sc.weather)
        self.traffic = TrafficManager(
            self.town, sc.traffic_density, self.np_random, self.friction, sc.traffic_speed_quantiles
        )
        self.traffic_vehicles = self.traffic.populate(self.road, ego)
        self.metrics = EpisodeMetrics(
            sc.vehicle,
            sc.near_miss_ttc,
            speed_limit=sc.town.speed_limit,
            hazard_time=sc.hazard_time if self.hazard_placed != "none" else None,
        )
        self._was_crashed = False
        self._first_collision = ""  # how the episode's first collision happened (records' first_collision)
        self.progress = self.route.start_s
        self.route_length = self.route.remaining(self.route.start_s)  # [m] as first planned
        self.reroutes = 0
        self.goal_distance = GoalDistance(self.town, self.route)
        self._to_goal, lane_index = self.goal_distance(ego.position, ego.heading)  # [m] the progress potential
        if self._successors_of is not self.town:
            self._successors, self._successors_of = road_successors(self.town), self.town
            self._conflicts = conflict_map(self.town)
        self.junction_entries = JunctionEntries(self._conflicts)
        self.route_lanes = route_lanes(self.town, self.route)
        self._road_edge = lane_index[:2] if self.town.graph.edges[lane_index[:2]]["kind"] == "road" else None
        self._last_steering = 0.0
        self._last_acc: float | None = None  # [m/s²] of the previous policy step
        self._acc = self._yaw_rate = 0.0
        self._scene = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        # AbstractEnv.reset without its two define_spaces() calls and its action_space.sample() for
        # info["action"]: gymnasium's spaces live as long as the env, so a seeded action_space keeps its
        # stream across episodes (highway-env would replace the space, and draw from it, at every reset).
        gym.Env.reset(self, seed=seed, options=options)
        if options and "config" in options:
            self.configure(options["config"])
        self.update_metadata()
        self.time = self.steps = 0
        self.done = False
        self._reset()
        self.road.neighbour_vehicles_connected_lanes = self.config["neighbour_vehicles_connected_lanes"]
        self.action_type.last_action = np.zeros_like(self.action_type.last_action)
        obs = self.observation_type.observe()
        info = self._info(obs)
        return obs, self._reset_info(info)

    def _reset_info(self, info: dict) -> dict:
        info = {k: v for k, v in info.items() if k != "action"}
        # The documented planning API (platform/observations.py RESET_INFO, docs/architecture.md).
        info["road_graph"] = self.town.graph
        info["goal"] = self.route.goal.copy()
        info["action_scale"] = {"acceleration": self.scenario.max_acceleration, "steering": self.scenario.max_steering}
        info["policy_dt"] = self.dt
        info["ego_size"] = {"length": float(self.vehicle.LENGTH), "width": float(self.vehicle.WIDTH)}
        return info

    def step(self, action: np.ndarray):
        ego = self.vehicle
        pos0, v0, h0 = ego.position.copy(), float(ego.speed), float(ego.heading)
        self.time += self.dt
        action = np.array(action, dtype=np.float64)
        action[0] = np.clip(action[0], -self.friction, self.friction)  # rain: less grip to brake and accelerate
        self._simulate(action)
        crashed = bool(ego.crashed) and not self._was_crashed  # a collision begins (counted once per contact)
        self._was_crashed = bool(ego.crashed)
        if crashed and not self._first_collision:  # before the traffic manager takes the other vehicle away
            parties = (*self.road.vehicles, *self.road.objects)
            self._first_collision = describe_collision(ego, parties, self._in_junction(ego.position))
        junction = self.junction_entries.step(ego, self.road.vehicles, self.route.nodes)
        self.traffic.step(self.road, ego)
        self._scene = None

        remaining_before = self.route.remaining(self.progress)
        self.progress, route_distance = self.route.project(ego.position, self.progress)
        if route_distance > self.scenario.off_route_distance:
            new_route = reroute(self.town, self.route, ego.lane_index[:2], ego.position)
            if new_route is not None:
                self.route, self.progress, route_distance = new_route, new_route.start_s, 0.0
                self.route_lanes = route_lanes(self.town, self.route)
                self.reroutes += 1
        route_progress = remaining_before - self.route.remaining(self.progress)
        # Progress pays the drop of the plan-independent road distance to the goal, at most the distance driven.
        moved = float(np.linalg.norm(ego.position - pos0))
        to_goal, lane_index = self.goal_distance(ego.position, ego.heading)
        progress_delta = float(np.clip(self._to_goal - to_goal, -moved, moved))
        self._to_goal = to_goal
        illegal_turn = self._entered_illegally(lane_index[:2])
        dt = self.dt
        sc = self.scenario
        self._acc = (ego.speed - v0) / dt
        step_jerk = jerk(self._acc, self._last_acc, dt)
        self._last_acc = self._acc
        self._yaw_rate = float(wrap_angle(ego.heading - h0)) / dt
        off_road, wrong_way, limit = self._road_status(ego)
        wrong_way = wrong_way or illegal_turn
        speeding = ego.speed > 1.05 * limit
        scene = self.scene()
        ttc = min_time_to_collision(ego.position, ego.velocity, scene.vehicles[:, :2], scene.vehicles[:, 4:6])
        if ego.crashed and not sc.collision_ends_episode:
            ego.crashed = False  # drive on; the other vehicle is removed by the traffic manager
        near_miss = self.metrics.update(
            dt=dt,
            distance=moved,
            v0=v0,
            v1=float(ego.speed),
            acceleration=self._acc,
            jerk=step_jerk,
            yaw_rate=self._yaw_rate,
            min_ttc=ttc,
            crashed=crashed,
            speeding=speeding,
            off_road=off_road,
            wrong_way=wrong_way,
            junction=junction,
        )
        arrived = self.progress >= self.route.goal_s - self.scenario.goal_tolerance
        off_route = route_distance > self.scenario.off_route_distance
        collided = crashed and sc.collision_ends_episode
        terminated = bool(arrived or collided or off_road or off_route)
        truncated = bool(not terminated and self.time >= self.scenario.duration - 1e-9)

        steering = float(ego.action["steering"])
        rewards = reward_terms(
            sc.reward,
            progress_delta=progress_delta,
            progress_scale=sc.town.speed_limit * dt,
            arrived=arrived,
            failed=crashed or off_road or off_route,
            near_miss=near_miss,
            steering_change=(steering - self._last_steering) / sc.max_steering,
            jerk=step_jerk,
            speed_ratio=ego.speed / limit,
            wrong_way=wrong_way,
            yield_violation=junction.violation,
        )
        self._last_steering = steering
        reward = weighted_reward(sc.reward, rewards)
        info: dict[str, Any] = {
            "speed": float(ego.speed),
            "crashed": crashed,
            "rewards": rewards,
            "route_progress": route_progress,  # [m] along the current plan (re-planning makes it jump)
            "illegal_turn": illegal_turn,
            "yield_violation": junction.violation,
        }
        if terminated or truncated:
            reason = (
                "success"
                if arrived
                else "collision"
                if collided
                else "off_road"
                if off_road
                else "off_route"
                if off_route
                else "time_limit"
            )
            done = self.route_length - self.route.remaining(self.progress)
            if self.reroutes:  # a re-plan (after crossing onto the oncoming lanes, say) may start near the goal
                done = min(done, self.metrics.path_length)
            info["episode_metrics"] = {
                **self.metrics.summary(bool(arrived), done, self.route_length),
                "reroutes": float(self.reroutes),
            }
            info["termination"] = reason
            info["episode_context"] = self.episode_context()
            if self.sampler is not None:
                self.sampler.record(bool(arrived), self.metrics.steps)
        return {}, float(reward), terminated, truncated, info

    def episode_context(self) -> dict[str, Any]:
        """What this episode was, as run: the records' ENV_CONTEXT_COLUMNS (placed counts and the hazard
        placed beside the targets), plus the sampler's curriculum level (-1 without a sampler)."""
        sc = self.scenario
        context = env_context(
            scenario=self.scenario_name,
            town=sc.town.label,
            lane_km=lane_kilometres(self.town),
            weather=sc.weather.kind,
            severity=sc.weather.severity,
            noise_level=sc.noise.max_level,
            traffic_density=sc.traffic_density,
            traffic_vehicles=self.traffic_vehicles,
            obstacle_density=sc.obstacle_density,
            obstacles_placed=self.obstacles_placed,
            hazard=self.hazard_placed,
            duration=sc.duration,
            complexity_index=complexity_index(
                self.traffic_vehicles, self.obstacles_placed, lane_kilometres(self.town), layout_arms(self.town)
            ),
            first_collision=self._first_collision,
        )
        return {**context, CURRICULUM_LEVEL: self.sampler.level if self.sampler is not None else -1}

    def _road_status(self, ego) -> tuple[bool, bool, float]:
        """Off the road?, driving against the lane?, and the lane's speed limit [m/s], from the nearest lane.

        The nearest lane by position alone (not highway-env's heading-weighted one, which would pick a
        lane in the ego's direction and hide wrong-way driving); junction boxes count as road.
        """
        lane = self.road.network.get_lane(self.road.network.get_closest_lane_index(ego.position))
        long, lat = lane.local_coordinates(ego.position)
        in_junction = self._in_junction(ego.position)
        off_road = not (lane.on_lane(ego.position, long, lat) or in_junction)
        heading_error = abs(wrap_angle(ego.heading - lane.heading_at(long)))
        wrong_way = (not in_junction) and heading_error > WRONG_WAY_ANGLE
        return off_road, bool(wrong_way), float(lane.speed_limit or self.scenario.town.speed_limit)

    def _entered_illegally(self, edge: tuple[str, str]) -> bool:
        """Whether the ego just entered road ``edge`` by a U-turn or against the junction's connectors."""
        if self.town.graph.edges[edge]["kind"] != "road" or edge == self._road_edge:
            return False
        legal = self._road_edge is None or edge[0] in self._successors.get(self._road_edge[1], ())
        self._road_edge = edge
        return not legal

    def _in_junction(self, position: np.ndarray) -> bool:
        if len(self.town.junctions) == 0:
            return False
        # Within the circle through the mouth corners of a junction's arms.
        reach = np.hypot(self.town.junction_half_sizes, self.scenario.town.half_road_width)
        return bool(np.any(np.linalg.norm(self.town.junctions - position, axis=1) <= reach))

    def scene(self) -> Scene:
        """The sensors' view of this step (computed once per step, shared by every wrapper)."""
        if self._scene is None:
            self._scene = build_scene(self)
        return self._scene

    # AbstractEnv's abstract hooks: this env computes reward and ends episodes in step() directly.
    def _reward(self, action) -> float:
        return 0.0

    def _is_terminated(self) -> bool:
        return False

    def _is_truncated(self) -> bool:
        return False
