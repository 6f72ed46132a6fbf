"""The observation schema: every named value the sensors write and the agents read (docs/sensors.md mirrors it).

Like the record schema (platform/records.py) it lives in the ground layer so that envs (which write
observations) and agents (which read them) share one definition without importing each other.
Sensors build vectors by name with ``Layout.pack``; agents and networks find a value with
``Layout.index(name)`` and take their input scales from ``Layout.scales``. Layouts read the tables
below when they are built, so a field added here reaches every sensor and agent built afterwards.

Keys of the Dict observation: ``lidar`` (rays, LIDAR_COLUMNS), ``camera`` (size, size, CAMERA_CHANNELS)
uint8, ``telemetry`` (telemetry_layout), ``graph`` {nodes (N, node_layout), adjacency (N, N),
mask (N,)} and ``valid`` (VALIDITY_FLAGS).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from urbanexp.platform.errors import UrbanexpError

POSITION_SCALE = 1 / 40.0  # [1/m] for ego-frame positions (waypoints, graph nodes)
VELOCITY_SCALE = 1 / 15.0  # [s/m]
SIZE_SCALE = 1 / 5.0  # [1/m] for vehicle and obstacle lengths and widths


class ObservationLayoutError(UrbanexpError):
    """An observation whose shape does not fit the schema (e.g. a checkpoint from an older layout)."""


@dataclass(frozen=True)
class Field:
    """One named value along the last axis of an observation array."""

    name: str
    unit: str
    meaning: str
    scale: float = 1.0  # [1/unit] networks multiply the raw value by it; 0 hides the value from them
    sigma: float = 0.0  # [unit] Gaussian noise σ per noise level (envs/sensors/noise.py)


# Absolute x, y get scale 0: a map-free policy should not key on where in one town it is, or it cannot
# transfer to another. Heading is cos/sin, not an angle, so that westbound (±π) reads as one direction.
TELEMETRY_FIELDS: tuple[Field, ...] = (
    Field("speed", "m/s", "speed", 1 / 15, 0.1),
    Field("acceleration", "m/s^2", "longitudinal acceleration over the last policy step", 1 / 4, 0.1),
    Field("heading_cos", "1", "cos of the heading in the world frame", 1.0, 0.01),
    Field("heading_sin", "1", "sin of the heading in the world frame", 1.0, 0.01),
    Field("yaw_rate", "rad/s", "yaw rate over the last policy step", 1.0, 0.01),
    Field("steering", "rad", "applied front-wheel steering angle", 2.0, 0.005),
    Field("x", "m", "position x in the world frame (the GPS)", 0.0, 0.5),
    Field("y", "m", "position y in the world frame (the GPS)", 0.0, 0.5),
    Field("goal_x", "m", "goal x in the ego frame", 1 / 100, 0.5),
    Field("goal_y", "m", "goal y in the ego frame", 1 / 100, 0.5),
    Field("distance_to_goal", "m", "distance to the goal along the route", 1 / 200, 0.5),
    Field("speed_limit", "m/s", "speed limit of the lane under the ego", 1 / 15, 0.0),
    # The right of way at the next junction lane on the route (platform/right_of_way.py; 100 m, 0, 10 s without one)
    Field("junction_distance", "m", "distance along the route to the next junction lane (0 in it)", 1 / 50, 0.5),
    Field("give_way", "0/1", "that lane must give way to a conflicting lane of higher priority", 1.0, 0.0),
    Field("conflict_time", "s", "first arrival of a higher-priority vehicle at its conflicts", 1 / 10, 0.1),
)
# After the fixed fields, per route waypoint i = 0, 1, ...: waypoint_{i}_x, waypoint_{i}_y.
WAYPOINT_FIELDS: tuple[Field, ...] = (
    Field("x", "m", "next route waypoint x in the ego frame", POSITION_SCALE, 0.2),
    Field("y", "m", "next route waypoint y in the ego frame", POSITION_SCALE, 0.2),
)

NODE_TYPES: tuple[str, ...] = ("ego", "vehicle", "obstacle", "waypoint")
EGO_NODE = 0  # the graph's first node is always the ego; the other node types follow in NODE_TYPES order
NODE_FEATURES: tuple[Field, ...] = (
    Field("x", "m", "position x in the ego frame", POSITION_SCALE),
    Field("y", "m", "position y in the ego frame", POSITION_SCALE),
    Field("vx", "m/s", "velocity x in the ego frame", VELOCITY_SCALE),
    Field("vy", "m/s", "velocity y in the ego frame", VELOCITY_SCALE),
    Field("cos_h", "1", "cos of the heading relative to the ego"),
    Field("sin_h", "1", "sin of the heading relative to the ego"),
    Field("length", "m", "footprint length (0 for waypoints)", SIZE_SCALE),
    Field("width", "m", "footprint width (0 for waypoints)", SIZE_SCALE),
    Field("priority", "rank", "priority of the lane under the node (highway-env's; 0 for obstacles)", 1 / 3),
)  # then the one-hot type, is_<type> for each of NODE_TYPES

LIDAR_HIT_KINDS: tuple[str, ...] = ("nothing", "vehicle", "obstacle", "road_edge")
LIDAR_COLUMNS: tuple[Field, ...] = (
    Field("x", "m", "hit x in the ego frame"),
    Field("y", "m", "hit y in the ego frame"),
    Field("kind", "code", "what the ray hit: the index into LIDAR_HIT_KINDS"),
)

CAMERA_CHANNELS: tuple[str, ...] = ("red", "green", "blue")  # (size, size, 3) uint8, row 0 farthest ahead

# ``valid``: 1.0 where the modality carries this step's measurement, 0.0 where noise blanked it
# (dropout or failure); a blanked modality's array is zeros and means nothing.
VALIDITY_FLAGS: tuple[str, ...] = ("lidar", "camera", "telemetry")


@dataclass(frozen=True)
class Layout:
    """The named columns, in order, of the last axis of one observation array."""

    what: str  # e.g. "telemetry", for messages
    fields: tuple[Field, ...]

    def __post_init__(self) -> None:
        names = tuple(f.name for f in self.fields)
        if len(set(names)) != len(names):
            raise ValueError(f"{self.what} layout repeats a field name: {names}")
        # Looked up on every step by the sensors: kept once per layout (the dataclass is frozen).
        object.__setattr__(self, "_names", names)
        object.__setattr__(self, "_index", {n: i for i, n in enumerate(names)})

    @property
    def names(self) -> tuple[str, ...]:
        return self._names

    @property
    def size(self) -> int:
        return len(self.fields)

    @property
    def scales(self) -> np.ndarray:
        return np.array([f.scale for f in self.fields], dtype=np.float32)

    @property
    def sigmas(self) -> np.ndarray:
        return np.array([f.sigma for f in self.fields], dtype=np.float64)

    def index(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"no {self.what} field {name!r}; fields: {', '.join(self.names)}") from None

    def indices(self, names: Iterable[str]) -> list[int]:
        return [self.index(n) for n in names]

    def pack(self, values: Mapping[str, object]) -> np.ndarray:
        """float32 array (..., size): ``values`` maps every field name to a scalar or an array of rows."""
        if values.keys() != self._index.keys():
            missing = [n for n in self._names if n not in values]
            extra = [n for n in values if n not in self._index]
            raise KeyError(f"{self.what} values do not match the schema: missing {missing}, unknown {extra}")
        columns = [values[n] for n in self._names]
        shape = _broadcast_shape(columns)
        if shape == ():
            return np.array(columns, dtype=np.float32)
        out = np.empty((*shape, len(columns)), dtype=np.float32)
        for i, column in enumerate(columns):
            out[..., i] = column
        return out

    def check_size(self, size: int) -> Layout:
        if size != self.size:
            raise ObservationLayoutError(
                f"{self.what} has {size} values per row, the observation schema has {self.size} "
                f"({', '.join(self.names)}); "
                "build the env and the agent with the same urbanexp version (retrain an older checkpoint)"
            )
        return self


def _broadcast_shape(columns: list) -> tuple[int, ...]:
    """``np.broadcast_shapes`` of the columns' shapes; Python numbers and a single array shape without its
    machinery (about 50 us a call: the sensors pack about five layouts a step)."""
    shapes = {np.shape(c) for c in columns if not isinstance(c, (float, int))}
    shapes.discard(())
    if len(shapes) <= 1:
        return shapes.pop() if shapes else ()
    return np.broadcast_shapes(*shapes)


def waypoint_names(i: int) -> tuple[str, str]:
    return tuple(f"waypoint_{i}_{f.name}" for f in WAYPOINT_FIELDS)


def telemetry_layout(waypoints: int) -> Layout:
    """TELEMETRY_FIELDS, then ``waypoints`` route points as waypoint_{i}_x, waypoint_{i}_y."""
    points = tuple(
        Field(name, f.unit, f"{f.meaning} ({i})", f.scale, f.sigma)
        for i in range(waypoints)
        for name, f in zip(waypoint_names(i), WAYPOINT_FIELDS, strict=True)
    )
    return Layout("telemetry", TELEMETRY_FIELDS + points)


def telemetry_layout_for(size: int) -> Layout:
    """The telemetry layout of an observation with ``size`` values (its waypoint count read from the size)."""
    waypoints, rest = divmod(size - len(TELEMETRY_FIELDS), len(WAYPOINT_FIELDS))
    if waypoints < 0 or rest:
        fixed = ", ".join(f.name for f in TELEMETRY_FIELDS)
        raise ObservationLayoutError(
            f"telemetry has {size} values; the observation schema has {len(TELEMETRY_FIELDS)} fixed fields ({fixed}) "
            f"and {len(WAYPOINT_FIELDS)} per waypoint; build the env and the agent with the same urbanexp version"
        )
    return telemetry_layout(waypoints)


def node_layout() -> Layout:
    """NODE_FEATURES, then the one-hot node type is_<type> for each of NODE_TYPES."""
    one_hot = tuple(Field(f"is_{t}", "0/1", f"the node is a {t}") for t in NODE_TYPES)
    return Layout("graph node", NODE_FEATURES + one_hot)


def pack_nodes(layout: Layout, node_type: str, columns: Mapping[str, object]) -> np.ndarray:
    """(n, F) rows of one node type: ``columns`` gives every non-type feature; the type one-hot is set here."""
    if node_type not in NODE_TYPES:
        raise KeyError(f"no node type {node_type!r}; types: {', '.join(NODE_TYPES)}")
    return np.atleast_2d(layout.pack({**columns, **_ONE_HOT[node_type]}))


_ONE_HOT = {kind: {f"is_{t}": float(t == kind) for t in NODE_TYPES} for kind in NODE_TYPES}  # pack_nodes' type columns


def lidar_layout() -> Layout:
    return Layout("lidar", LIDAR_COLUMNS)


def lidar_hit_kind(name: str) -> int:
    """The code of a LiDAR hit kind in the ``kind`` column."""
    try:
        return LIDAR_HIT_KINDS.index(name)
    except ValueError:
        raise KeyError(f"no lidar hit kind {name!r}; kinds: {', '.join(LIDAR_HIT_KINDS)}") from None


def validity_layout() -> Layout:
    """The ``valid`` observation: per modality of VALIDITY_FLAGS, 1.0 if measured this step, 0.0 if blanked."""
    return Layout(
        "valid", tuple(Field(m, "0/1", f"the {m} array holds this step's measurement") for m in VALIDITY_FLAGS)
    )


def validity_index(modality: str) -> int:
    """Position of ``modality``'s flag in the ``valid`` observation."""
    return validity_layout().index(modality)


# How the schema reads each named array of the Dict observation, from the size of its last axis.
_READERS: dict[str, Callable[[int], Layout]] = {
    "telemetry": lambda n: telemetry_layout_for(n),
    "graph.nodes": lambda n: node_layout().check_size(n),
    "lidar": lambda n: lidar_layout().check_size(n),
    "valid": lambda n: validity_layout().check_size(n),
}


def layout_for(key: str, size: int) -> Layout | None:
    """The schema's layout of the named array ``key`` (``graph.nodes`` for the graph's nodes) whose last axis has
    ``size`` columns; None for an array the schema does not describe or cannot read at that size."""
    reader = _READERS.get(key)
    try:
        return None if reader is None else reader(size)
    except ObservationLayoutError:
        return None


def _array_sizes(observation_space) -> dict[str, int]:
    spaces = dict(observation_space.spaces)
    if "graph" in spaces:
        spaces["graph.nodes"] = spaces["graph"]["nodes"]
    return {key: spaces[key].shape[-1] for key in _READERS if key in spaces}


def observation_signature(observation_space) -> dict[str, list[str]]:
    """The schema's field names for each named array of a Dict observation space (those the schema can read).

    Saved beside a checkpoint and compared on load (``check_signature``), so an agent trained before a
    field was added cannot silently read its inputs shifted by one.
    """
    signature: dict[str, list[str]] = {}
    for key, size in _array_sizes(observation_space).items():
        try:
            signature[key] = list(_READERS[key](size).names)
        except ObservationLayoutError:
            continue  # an array this schema cannot read: the agent built on it reads it its own way
    return signature


def check_signature(saved: Mapping[str, list[str]], observation_space, where: str) -> None:
    """Raise if ``saved`` (an ``observation_signature``) names other fields than the current schema reads."""
    sizes = _array_sizes(observation_space)
    for key, names in saved.items():
        try:
            current: object = list(_READERS[key](sizes[key]).names)
        except (KeyError, ObservationLayoutError) as exc:
            current = f"nothing that fits ({exc})"
        if list(names) != current:
            raise ObservationLayoutError(
                f"{where} was saved with {key} fields {list(names)}, this urbanexp's observation schema reads "
                f"{current}; retrain it, or load it with the urbanexp version that trained it"
            )


# Nested keys of the Dict observation (the graph's nodes, adjacency and mask) joined to their parent's key, as
# flat forms (envs/wrappers.py), ONNX inputs and demonstration files name them: "graph/nodes".
LEAF_SEPARATOR = "/"


def leaf_spaces(space, prefix: str = "") -> dict:
    """The leaf spaces of a (nested) Dict space by key, nested keys joined with LEAF_SEPARATOR, in the space's order."""
    leaves: dict = {}
    for key, sub in space.spaces.items():
        name = f"{prefix}{key}"
        nested = isinstance(getattr(sub, "spaces", None), Mapping)
        leaves.update(leaf_spaces(sub, f"{name}{LEAF_SEPARATOR}") if nested else {name: sub})
    return leaves


def leaf_values(observation: Mapping, prefix: str = "") -> dict:
    """An observation's arrays by leaf key (``leaf_spaces``'s keys), in its order."""
    leaves: dict = {}
    for key, value in observation.items():
        name = f"{prefix}{key}"
        leaves.update(leaf_values(value, f"{name}{LEAF_SEPARATOR}") if isinstance(value, Mapping) else {name: value})
    return leaves


def nest_leaves(leaves: Mapping) -> dict:
    """``leaf_values`` undone: values by leaf key back into the nested observation dict."""
    out: dict = {}
    for key, value in leaves.items():
        *parents, last = key.split(LEAF_SEPARATOR)
        node = out
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    return out


# The planning API (docs/architecture.md): what TownEnv.reset puts in its info, key -> meaning.
RESET_INFO = {
    "road_graph": "networkx DiGraph of the town: node pos [m]; edge length [m], kind, lanes, geometry [m]",
    "goal": "(2,) goal position in the world frame [m]",
    "action_scale": "{acceleration [m/s^2], steering [rad]} that the actions ±1 map to",
    "policy_dt": "policy step [s] (1 / policy_frequency)",
    "ego_size": "{length, width} of the ego's footprint [m]; highway-env's bicycle model uses length as wheelbase",
}
