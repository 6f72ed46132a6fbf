"""Typed, strictly loaded configuration of an urban scenario (all of it lands in MLflow params)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Literal

from urbanexp.platform.config import require


@dataclass(frozen=True)
class TownSpec:
    """Geometry of a town.

    ``grid``: rows×cols four-way junctions; ``straight``: one straight road; ``t-junction``,
    ``skewed`` (two roads crossing at ``skew_angle``) and ``five-way``: one junction whose arms run
    ``stub_length`` metres out of town; ``mixed``: a T-junction, a skewed crossing and a four-way
    junction in a row, ``block_length`` apart; ``bridge``: a straight road whose two lanes per
    direction drop to one across a ``bridge_length`` span with no shoulder (traffic must merge);
    ``roundabout``: a ring of ``ring_lanes`` lanes around an island of ``ring_radius`` with four arms.
    """

    layout: Literal["grid", "straight", "t-junction", "skewed", "five-way", "mixed", "bridge", "roundabout"] = "grid"
    rows: int = 2
    cols: int = 2
    block_length: float = 150.0  # [m] junction centre to junction centre
    stub_length: float = 80.0  # [m] roads leaving the grid at its border
    straight_length: float = 100.0  # [m] length of the ``straight`` layout
    lanes_per_direction: int = 2
    lane_width: float = 4.0  # [m]
    speed_limit: float = 13.9  # [m/s] (50 km/h)
    junction_speed_limit: float = 9.0  # [m/s] inside junction boxes
    skew_angle: float = 60.0  # [deg] between the two roads of the ``skewed`` layout
    bridge_length: float = 200.0  # [m] of the one-lane span of the ``bridge`` layout
    taper_length: float = 40.0  # [m] over which the dropped lane merges into the other
    ring_radius: float = 20.0  # [m] of the roundabout's central island
    ring_lanes: int = 2  # lanes of the roundabout's ring (1 or 2)
    entry_radius: float = 12.0  # [m] of the arcs joining the arms to the ring

    def validate(self, where: str) -> None:
        require(self.rows >= 1 and self.cols >= 1, where, f"rows and cols must be >= 1, got {self.rows}x{self.cols}")
        require(
            self.lanes_per_direction in (1, 2, 3),
            where,
            f"lanes_per_direction must be 1-3, got {self.lanes_per_direction}",
        )
        require(self.lane_width > 2.5, where, f"lane_width must exceed 2.5 m, got {self.lane_width}")
        half = self.half_road_width + 4.0
        require(
            self.block_length >= 2 * half + 20,
            where,
            f"block_length must be at least {2 * half + 20:.0f} m, got {self.block_length}",
        )
        require(20.0 <= self.skew_angle <= 90.0, where, f"skew_angle must be 20-90 degrees, got {self.skew_angle}")
        require(
            self.ring_lanes in (1, 2) and self.ring_radius >= 8.0 and self.entry_radius >= 5.0,
            where,
            "ring_lanes must be 1 or 2, ring_radius at least 8 m and entry_radius at least 5 m",
        )
        require(
            self.stub_length > 10 and self.straight_length > 20,
            where,
            "stub_length must exceed 10 m and straight_length 20 m",
        )
        require(self.speed_limit > 0 and self.junction_speed_limit > 0, where, "speed limits must be positive")

    @property
    def label(self) -> str:
        """Layout and size, e.g. grid-2x2, as in the episode records."""
        return f"grid-{self.rows}x{self.cols}" if self.layout == "grid" else self.layout

    @property
    def half_road_width(self) -> float:
        return self.lanes_per_direction * self.lane_width


@dataclass(frozen=True)
class VehicleModelConfig:
    """Longitudinal model behind the energy metric: P = (m a + m g c_rr + ½ ρ c_d A v²) v."""

    mass: float = 1500.0  # [kg]
    rolling_resistance: float = 0.012  # c_rr [-]
    drag_coefficient: float = 0.29  # c_d [-]
    frontal_area: float = 2.2  # A [m²]
    air_density: float = 1.2  # ρ [kg/m³]
    drivetrain_efficiency: float = 0.9  # share of battery energy reaching the wheels [-]
    regenerative_share: float = 0.6  # share of braking power recovered [-]

    def validate(self, where: str) -> None:
        require(self.mass > 0, where, f"mass must be positive, got {self.mass}")
        require(0 < self.drivetrain_efficiency <= 1, where, "drivetrain_efficiency must be in (0, 1]")
        require(0 <= self.regenerative_share <= 1, where, "regenerative_share must be in [0, 1]")


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the paper's Eq. 7: r = w1 r_efficiency + w2 r_safety + w3 r_comfort + w4 r_legality."""

    # w1; r_efficiency = drop of the road distance to the goal (envs/towns/route.py GoalDistance, independent of
    # the current plan), capped at the distance driven, over (speed limit · dt); plus the arrival bonus
    efficiency: float = 1.0
    safety: float = 1.0  # w2; r_safety = -collision_penalty on collision or leaving road/route, -near-miss step
    comfort: float = 0.2  # w3; r_comfort = -(|Δ steering| / steering range + |jerk| / 20 m/s³)
    # w4; r_legality = -(relative speeding + wrong-way flag, a U-turn counting as wrong-way, + yield_violation on
    # the step the ego enters a junction without giving way)
    legality: float = 0.5
    arrival_bonus: float = 10.0
    collision_penalty: float = 10.0
    # r_legality's cost of one yield violation (platform/right_of_way.py), once per junction entry: at w4 0.5 it
    # costs what 2.5 steps of progress at the limit earn, a quarter of the collision it risks
    yield_violation: float = 5.0
    shaping: bool = True  # ablation ("no shaping"): False pays only the arrival bonus and the failure penalty
    # True: r_efficiency pays at most 1 per step (the town's speed limit · dt), so driving over the limit earns
    # no more progress and its legality cost makes speeding a loss. False (the default) pays every metre: at
    # speed ratio s > 1 a step earns s - legality · (s - 1), more the faster the car goes. Measured on town-ppo's
    # seed 1 (docs/learning.md): True halved its time over the limit; its success fell from 0.57 to 0.39.
    progress_at_limit: bool = False


@dataclass(frozen=True)
class LidarConfig:
    rays: int = 64
    range: float = 50.0  # [m]

    def validate(self, where: str) -> None:
        require(4 <= self.rays <= 1024, where, f"rays must be 4-1024, got {self.rays}")
        require(self.range > 0, where, f"range must be positive, got {self.range}")


@dataclass(frozen=True)
class CameraConfig:
    size: int = 64  # [px] square raster
    metres_per_pixel: float = 0.75  # [m/px]
    behind: float = 6.0  # [m] of road shown behind the ego

    def validate(self, where: str) -> None:
        require(16 <= self.size <= 256, where, f"size must be 16-256 px, got {self.size}")
        require(self.metres_per_pixel > 0, where, "metres_per_pixel must be positive")


@dataclass(frozen=True)
class GraphConfig:
    vehicles: int = 8  # K nearest vehicles
    obstacles: int = 4
    waypoints: int = 5
    radius: float = 40.0  # [m] vehicles farther than this are left out
    edge_radius: float = 25.0  # [m] nodes closer than this are joined by an edge


SEVERITY_LEVELS = 8  # severities and noise levels run 0-7
# Environment conditions of the paper's Fig. 7(c): label -> the weather it stands for.
CONDITIONS = {
    "sunny": {"kind": "sunny", "severity": 0},
    "rain": {"kind": "rain", "severity": 4},
    "fog": {"kind": "fog", "severity": 4},
    "night": {"kind": "night", "severity": 4},
}
DENSITY_LEVELS = 10  # traffic and obstacle levels run 0-9
TRAFFIC_PER_LEVEL = 0.6  # vehicles per km of lane per traffic level
OBSTACLES_PER_LEVEL = 0.5  # obstacles per km of lane per obstacle level
# The most vehicles (or parked obstacles) a lane holds at a standstill: one per 6.7 m (a 4.5 m car and a 2.2 m
# gap), the jam density [per km of lane]; any density above it describes no road.
JAM_DENSITY = 150.0
# simulation_core values that compute the same episodes bit for bit under one name in a job's id (suites/jobs.py),
# so that jobs run before the vector core existed (on "fast", then the default) keep their ids
SAME_CORE_IN_ID = {"vector": "fast"}
MAX_DURATION = 3600.0  # [s] an episode's time limit at most (the shipped suites use 12-120 s)


@dataclass(frozen=True)
class WeatherConfig:
    """Weather and its severity 0-7; effects in envs/sim/weather.py and envs/sensors/weather.py (docs/sensors.md)."""

    kind: Literal["sunny", "rain", "fog", "night"] = "sunny"
    severity: int = 0

    def validate(self, where: str) -> None:
        require(0 <= self.severity < SEVERITY_LEVELS, where, f"severity must be 0-7, got {self.severity}")


@dataclass(frozen=True)
class ModalityNoise:
    """Per-modality values for lidar, camera and telemetry."""

    lidar: float = 0.0
    camera: float = 0.0
    telemetry: float = 0.0


@dataclass(frozen=True)
class NoiseConfig:
    """Sensor noise of the paper's Eq. 11 (o + ε, ε ~ N(0, σ²)), dropout and failures, per modality.

    ``level`` 0-7 scales each modality's σ (docs/sensors.md lists σ per level); ``dropout`` is the
    chance a modality is blank in a given step; ``failure_rate`` is the chance per second that a
    modality fails and stays blank for ``failure_duration`` seconds.
    """

    level: ModalityNoise = field(default_factory=ModalityNoise)
    dropout: ModalityNoise = field(default_factory=ModalityNoise)
    failure_rate: ModalityNoise = field(default_factory=ModalityNoise)  # [1/s]
    failure_duration: float = 2.0  # [s]

    def validate(self, where: str) -> None:
        for name in ("lidar", "camera", "telemetry"):
            level = getattr(self.level, name)
            require(
                0 <= level < SEVERITY_LEVELS and level == int(level),  # the range first: int() of inf raises
                where,
                f"level.{name} must be an integer 0-7, got {level}",
            )
            require(0 <= getattr(self.dropout, name) <= 1, where, f"dropout.{name} must be in [0, 1]")
            require(getattr(self.failure_rate, name) >= 0, where, f"failure_rate.{name} must be >= 0")
        require(self.failure_duration > 0, where, "failure_duration must be positive")

    @property
    def max_level(self) -> int:
        return int(max(self.level.lidar, self.level.camera, self.level.telemetry))

    @property
    def active(self) -> bool:
        return any(
            getattr(part, m) > 0
            for part in (self.level, self.dropout, self.failure_rate)
            for m in ("lidar", "camera", "telemetry")
        )


# The towns a training sampler may draw from, simplest first, and those kept for transfer tests.
TRAINING_TOWNS = ("t-junction", "town-grid", "town-grid-3x3")
HELD_OUT_TOWNS = ("skewed-crossing", "five-way", "town-grid-4x4", "mixed-town", "bridge", "roundabout-town")


@dataclass(frozen=True)
class RandomizationConfig:
    """Per-episode domain randomization for training, with a curriculum (the ablation turns it off).

    Each episode draws a town from ``towns``, a traffic density, a weather and sensor noise levels,
    and nothing else: it starts from the suite's resolved scenario, takes the drawn town's layout and
    registered defaults (t-junction's 40 s duration, say), and the suite's explicit params win over
    those defaults (a suite's ``duration``, ``obstacle_density`` or ``hazard`` holds in every town).
    Explicit params it would draw anyway (town, traffic_density, traffic_level, weather, and
    noise.level unless ``max_noise_level`` is 0) are errors. With the curriculum on, level k of
    ``levels`` unlocks the first (k+1)/levels of the towns and of each range; an env moves up a level
    when its success rate over the last ``window`` episodes reaches ``promote_at``, and at the latest on
    a schedule: after ``final_level_steps`` of its own env steps it is at the last level (linearly in
    between), so the full training distribution is reached inside the budget whatever the success
    rate. A train job whose suite leaves it 0 sets it to half its per-env budget. Without it every
    episode draws from the full ranges. With ``statistics`` (a file from ``urbanexp scenarios
    import-nuscenes``) the traffic density and the night and rain shares are drawn from the recorded
    distribution instead (the density capped by the curriculum), and so are the parked-car obstacle
    density, the background vehicles' desired speeds and a hard-braking lead (docs/scenarios.md).
    """

    enabled: bool = False
    towns: tuple[str, ...] = TRAINING_TOWNS
    traffic_density: tuple[float, float] = (0.0, 3.0)  # vehicles per km of lane
    weather: tuple[str, ...] = ("sunny", "rain", "fog", "night")
    max_severity: int = 4
    max_noise_level: int = 2
    curriculum: bool = True
    levels: int = 4
    promote_at: float = 0.6
    window: int = 20
    final_level_steps: int = 0  # env steps of one env by which the last level is reached; 0: success alone
    statistics: str | None = None  # a scenario-statistics file (urbanexp scenarios import-nuscenes) to draw from

    def validate(self, where: str) -> None:
        require(len(self.towns) > 0, where, "towns must name at least one scenario")
        held = sorted(set(self.towns) & set(HELD_OUT_TOWNS))
        require(
            not held,
            where,
            f"held-out towns may not be sampled in training: {', '.join(held)}; held-out: {', '.join(HELD_OUT_TOWNS)}",
        )
        require(
            0 <= self.traffic_density[0] <= self.traffic_density[1] <= JAM_DENSITY,
            where,
            f"traffic_density must be [low, high], 0 <= low <= high <= {JAM_DENSITY:g} (the jam density, "
            f"vehicles per km of lane), got {list(self.traffic_density)}",
        )
        bad = sorted(set(self.weather) - {"sunny", "rain", "fog", "night"})
        require(
            not bad and self.weather,
            where,
            f"weather kinds must be among sunny, rain, fog, night; got {', '.join(bad) or 'none'}",
        )
        require(
            0 <= self.max_severity < SEVERITY_LEVELS and 0 <= self.max_noise_level < SEVERITY_LEVELS,
            where,
            "max_severity and max_noise_level must be 0-7",
        )
        require(
            self.levels >= 1 and self.window >= 1 and 0 < self.promote_at <= 1 and self.final_level_steps >= 0,
            where,
            "levels and window must be >= 1, promote_at in (0, 1] and final_level_steps >= 0",
        )


@dataclass(frozen=True)
class SensorConfig:
    lidar: LidarConfig = field(default_factory=LidarConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    graph: GraphConfig = field(default_factory=GraphConfig)
    waypoint_spacing: float = 8.0  # [m] between the route waypoints in telemetry and graph


@dataclass(frozen=True)
class ScenarioConfig:
    """Everything that defines an urban scenario apart from its seed."""

    town: TownSpec = field(default_factory=TownSpec)
    # "vector": the fast layer with the traffic's decisions, kinematics and lane lookups as arrays
    # (envs/sim/vector_road.py); "fast": the same traffic one vehicle at a time; "stock": highway-env's own code
    # paths. All three give the same episodes bit for bit (docs/simulation.md); stock and fast are for checks.
    simulation_core: Literal["fast", "stock", "vector"] = "vector"
    traffic_density: float = 2.0  # background vehicles per km of lane
    obstacle_density: float = 0.0  # static obstacles (parked cars, road works) per km of lane
    traffic_level: int | None = None  # 0-9: sets traffic_density to TRAFFIC_PER_LEVEL × level
    obstacle_level: int | None = None  # 0-9: sets obstacle_density to OBSTACLES_PER_LEVEL × level
    traffic_speed_quantiles: tuple[float, ...] = ()
    """[m/s] background vehicles' desired speeds, p0 to p100 evenly spaced, each vehicle drawing its own (capped
    by its lane's limit); () for 80-100% of the limit. Set from recorded traffic by randomize.statistics."""
    hazard: Literal["none", "lead_brake", "cut_in"] = "none"  # a scripted emergency ahead of the ego
    hazard_time: float = 3.0  # [s] into the episode when the hazard strikes
    collision_ends_episode: bool = True
    """False: a collision is counted and paid for, and the episode goes on (the ego's crash flag is cleared, the
    other vehicle leaves), so ``collisions`` per episode is a count as in the paper's Fig. 4(a)."""
    duration: float = 80.0  # [s] time limit of an episode
    policy_frequency: int = 5  # [Hz]
    simulation_frequency: int = 15  # [Hz]
    min_route_segments: int = 3  # road segments a route crosses, at least
    min_route_turns: int = 1
    goal_tolerance: float = 4.0  # [m] along the route
    off_route_distance: float = 10.0  # [m] from the route centre line ends the episode
    near_miss_ttc: float = 1.5  # [s] time-to-collision below which a near miss is counted
    initial_speed: float = 6.0  # [m/s]
    initial_heading_noise: float = 0.0  # [rad] the ego starts up to this far off its lane heading
    max_acceleration: float = 4.0  # [m/s²] the action maps [-1, 1] to ±this
    max_steering: float = 0.5  # [rad] the action maps [-1, 1] to ±this
    weather: WeatherConfig = field(default_factory=WeatherConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    randomize: RandomizationConfig = field(default_factory=RandomizationConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    vehicle: VehicleModelConfig = field(default_factory=VehicleModelConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)

    def validate(self, where: str) -> None:
        for name in ("traffic_density", "obstacle_density"):
            value = getattr(self, name)
            require(
                0 <= value <= JAM_DENSITY,
                where,
                f"{name} must be 0-{JAM_DENSITY:g} per km of lane (the jam density), got {value:g}",
            )
        for name in ("traffic_level", "obstacle_level"):
            level = getattr(self, name)
            require(level is None or 0 <= level < DENSITY_LEVELS, where, f"{name} must be 0-9, got {level}")
        require(
            0 < self.duration <= MAX_DURATION,
            where,
            f"duration must be more than 0 and at most {MAX_DURATION:g} s (an hour), got {self.duration:g}",
        )
        q = self.traffic_speed_quantiles
        require(
            not q or (len(q) >= 2 and q[0] >= 0 and all(a <= b for a, b in zip(q, q[1:], strict=False))),
            where,
            f"traffic_speed_quantiles must be empty or at least 2 non-decreasing speeds >= 0 [m/s], got {list(q)}",
        )
        require(
            self.policy_frequency > 0 and self.simulation_frequency % self.policy_frequency == 0,
            where,
            "simulation_frequency must be a positive multiple of policy_frequency",
        )
        require(
            self.min_route_segments >= 1 and self.min_route_turns >= 0,
            where,
            "min_route_segments must be >= 1 and min_route_turns >= 0",
        )
        require(
            not (self.simulation_core == "stock" and self.town.layout == "bridge"),
            where,
            "the bridge layout cannot run with simulation_core: stock (highway-env's own road network raises "
            "IndexError past the lane drop, docs/simulation.md); use simulation_core: fast",
        )

    def with_levels(self) -> ScenarioConfig:
        """The densities that ``traffic_level`` and ``obstacle_level`` stand for, when given."""
        changes = {}
        if self.traffic_level is not None:
            changes["traffic_density"] = TRAFFIC_PER_LEVEL * self.traffic_level
        if self.obstacle_level is not None:
            changes["obstacle_density"] = OBSTACLES_PER_LEVEL * self.obstacle_level
        return dataclasses.replace(self, **changes) if changes else self
