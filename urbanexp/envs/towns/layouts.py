"""The town layouts (grid, single junctions, mixed, bridge, straight, roundabout) built with ``TownBuilder``."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from highway_env.road.lane import LineType, StraightLane

from urbanexp.envs.config import TownSpec
from urbanexp.envs.towns.builder import Town, TownBuilder
from urbanexp.envs.towns.junctions import lateral
from urbanexp.envs.towns.roundabout import build_roundabout
from urbanexp.platform.geometry import unit

# Sides of a junction, as unit vectors pointing from the junction centre outwards.
SIDES = {"E": np.array([1.0, 0.0]), "S": np.array([0.0, 1.0]), "W": np.array([-1.0, 0.0]), "N": np.array([0.0, -1.0])}
OPPOSITE = {"E": "W", "W": "E", "N": "S", "S": "N"}


@lru_cache(maxsize=16)
def build_town(spec: TownSpec) -> Town:
    """Build (and cache: towns are immutable) the town described by ``spec``."""
    builders = {
        "grid": _build_grid,
        "straight": _build_straight,
        "mixed": _build_mixed,
        "bridge": _build_bridge,
        "roundabout": lambda s: build_roundabout(TownBuilder(s)),
    }
    return builders.get(spec.layout, _build_single_junction)(spec)


def _build_grid(spec: TownSpec) -> Town:
    b = TownBuilder(spec)
    centres = {
        (i, j): np.array([i * spec.block_length, j * spec.block_length])
        for i in range(spec.cols)
        for j in range(spec.rows)
    }
    priorities = {"E": 3, "W": 3, "N": 1, "S": 1}  # east-west roads have the right of way
    halves = {key: b.junction(f"J{key[0]}{key[1]}", c, SIDES, priorities) for key, c in centres.items()}
    sources = []
    for (i, j), c in centres.items():
        for side, vec in SIDES.items():
            neighbour = (i + int(vec[0]), j + int(vec[1]))
            start = c + halves[(i, j)] * vec
            if neighbour in centres:
                end = centres[neighbour] - halves[neighbour] * vec
                b.road(
                    f"J{i}{j}:{side}:out",
                    f"J{neighbour[0]}{neighbour[1]}:{OPPOSITE[side]}:in",
                    start,
                    end,
                    priorities[side],
                )
            else:  # a stub leaving the grid, and the one coming back in
                sources.append(b.stub(f"J{i}{j}", side, start, vec))
    return b.town(sources)


def _arms(spec: TownSpec) -> dict[str, np.ndarray]:
    """Arm directions of the single-junction layouts."""
    if spec.layout == "t-junction":
        angles = {"E": 0.0, "S": 90.0, "W": 180.0}
    elif spec.layout == "skewed":
        angles = {"E": 0.0, "A": spec.skew_angle, "W": 180.0, "B": 180.0 + spec.skew_angle}
    else:  # five-way
        angles = {f"A{k}": 72.0 * k for k in range(5)}
    return {name: _unit(a) for name, a in angles.items()}


def _build_single_junction(spec: TownSpec) -> Town:
    b = TownBuilder(spec)
    arms = _arms(spec)
    main = {"t-junction": "EW", "skewed": "EW"}.get(spec.layout, "")  # the through road has the right of way
    priorities = {name: (3 if name in main else 1) if main else 2 for name in arms}
    half = b.junction("J", np.zeros(2), arms, priorities)
    sources = [b.stub("J", name, half * vec, vec) for name, vec in arms.items()]
    return b.town(sources)


def _unit(degrees: float) -> np.ndarray:
    return unit(np.radians(degrees))


def _build_mixed(spec: TownSpec) -> Town:
    """Three junction geometries on one east-west main road (which has the right of way)."""
    b = TownBuilder(spec)
    arms = {
        "J0": {"W": _unit(180), "E": _unit(0), "S": _unit(90)},
        "J1": {"W": _unit(180), "E": _unit(0), "A": _unit(180 + spec.skew_angle), "B": _unit(spec.skew_angle)},
        "J2": dict(SIDES),
    }
    centres = {name: np.array([k * spec.block_length, 0.0]) for k, name in enumerate(arms)}
    halves = {
        name: b.junction(name, centres[name], a, {arm: 3 if arm in "EW" else 1 for arm in a})
        for name, a in arms.items()
    }
    links = {("J0", "E"): ("J1", "W"), ("J1", "E"): ("J2", "W")}
    links.update({v: k for k, v in links.items()})
    sources = []
    for name, a in arms.items():
        for arm, vec in a.items():
            start = centres[name] + halves[name] * vec
            if (name, arm) in links:
                other, other_arm = links[(name, arm)]
                end = centres[other] + halves[other] * arms[other][other_arm]
                b.road(f"{name}:{arm}:out", f"{other}:{other_arm}:in", start, end, 3)
            else:
                sources.append(b.stub(name, arm, start, vec))
    return b.town(sources)


def _build_bridge(spec: TownSpec) -> Town:
    """Each direction: a two-lane approach, a taper where the outer lane merges, the one-lane span, a
    two-lane exit. The span's curb hugs its single lane: there is no shoulder to escape to."""
    b = TownBuilder(spec)
    w = spec.lane_width
    approach, taper, span = spec.stub_length, spec.taper_length, spec.bridge_length
    total = 2 * approach + 2 * taper + span
    for sign, (src, dst) in ((1.0, ("W", "E")), (-1.0, ("E", "W"))):
        u = np.array([sign, 0.0])
        n = lateral(u)
        origin = np.array([0.0 if sign > 0 else total, 0.0])

        def at(s: float, origin=origin, u=u) -> np.ndarray:  # a point on the centre line, s metres along
            return origin + s * u

        nodes = [f"{src}:source", f"{dst}bound:taper", f"{dst}bound:span", f"{dst}bound:exit", f"{dst}:sink"]
        b.road(nodes[0], nodes[1], at(0.0), at(approach), 0)
        # The taper: lane 0 runs on, lane 1 closes in on it and ends where the span begins.
        t0, t1 = at(approach), at(approach + taper)
        lanes = [
            StraightLane(
                t0 + 0.5 * w * n,
                t1 + 0.5 * w * n,
                width=w,
                priority=1,
                speed_limit=spec.speed_limit,
                line_types=(LineType.CONTINUOUS, LineType.STRIPED),
            ),
            StraightLane(
                t0 + 1.5 * w * n,
                t1 + 0.5 * w * n,
                width=w,
                priority=0,
                speed_limit=spec.speed_limit,
                line_types=(LineType.STRIPED, LineType.CONTINUOUS),
            ),
        ]
        for lane in lanes:
            b.net.add_lane(nodes[1], nodes[2], lane)
        b.curbs.append((*(t0 + 2 * w * n), *(t1 + w * n)))
        b.edge(nodes[1], nodes[2], "road")
        b.road_edges.append((nodes[1], nodes[2]))
        s0, s1 = at(approach + taper), at(approach + taper + span)
        b.net.add_lane(
            nodes[2],
            nodes[3],
            StraightLane(
                s0 + 0.5 * w * n,
                s1 + 0.5 * w * n,
                width=w,
                priority=1,
                speed_limit=spec.speed_limit,
                line_types=(LineType.CONTINUOUS, LineType.CONTINUOUS),
            ),
        )
        b.curbs.append((*(s0 + w * n), *(s1 + w * n)))
        b.edge(nodes[2], nodes[3], "road")
        b.road_edges.append((nodes[2], nodes[3]))
        b.road(nodes[3], nodes[4], s1, at(total), 0)
    return b.town([("W:source", "Ebound:taper"), ("E:source", "Wbound:taper")])


def _build_straight(spec: TownSpec) -> Town:
    b = TownBuilder(spec)
    start, end = np.array([0.0, 0.0]), np.array([spec.straight_length, 0.0])
    # The two directions share no node, so traffic never U-turns at the ends.
    b.road("W:source", "E:sink", start, end, 0)
    b.road("E:source", "W:sink", end, start, 0)
    return b.town([("W:source", "E:sink"), ("E:source", "W:sink")])
