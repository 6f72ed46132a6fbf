"""The junction regulation's per-vehicle work as arrays, for the vector core (vector_road.py ``VectorTownRoad``).

- ``predicted_paths``: every controlled vehicle's 3 s constant-speed path along its route, the stock
  ``ControlledVehicle.predict_trajectory_constant_speed`` through ``IndexedRoadNetwork.position_heading_along_route``,
  for all such vehicles in one set of array expressions: the start from ``LaneTable.local``, the walk along the
  route as the same subtractions in the same order, the points from ``LaneTable.centre_at`` and ``heading_at``, so
  the paths are bit-identical to fast's. Other vehicles (the ego, kinds with their own prediction) are predicted one
  by one as on the fast layer.
- ``pairs_apart``: the fast layer's box pre-filter (``TownRoad.paths_apart``) of every pair at once.
- ``release_yielding`` and ``resolve_conflict``: the two halves of the stock ``RegulatedRoad.enforce_road_rules``
  (highway_env/road/regulation.py), its pair loop's body taken out so that the caller runs it on the pairs the
  pre-filter leaves.
"""

from __future__ import annotations

import numpy as np
from highway_env.vehicle.controller import ControlledVehicle, MDPVehicle

from urbanexp.envs.sim.fast_road import TIMES, predict_trajectory
from urbanexp.envs.sim.lane_index import IndexedRoadNetwork
from urbanexp.envs.sim.lane_table import dot_rows

Paths = dict[int, tuple[np.ndarray, np.ndarray]]  # id(vehicle) -> positions (T, 2), headings (T,)


def _batchable(v, network) -> bool:
    return (
        isinstance(v, ControlledVehicle)
        and type(v).predict_trajectory_constant_speed is ControlledVehicle.predict_trajectory_constant_speed
        and v.road.network is network
        and id(v.lane) in network.table.row
    )


def _route_rows(v, network: IndexedRoadNetwork, farthest: float) -> list[int] | None:
    """Table rows of the route lanes that the stock walk from ``v``'s lane reaches at ``farthest`` metres (the
    largest of its path's longitudinals: no other walks farther), or None where one is not in the table."""
    table = network.table
    route = v.route or [v.lane_index]
    lane = network.get_lane(network.route_lane_index(route[0], v.lane_index))
    rows = [table.row.get(id(lane))]
    while len(route) > len(rows) and farthest > lane.length:
        farthest -= lane.length
        lane = network.get_lane(network.route_lane_index(route[len(rows)], v.lane_index))
        rows.append(table.row.get(id(lane)))
    return None if None in rows else rows


def predicted_paths(vehicles: list, network: IndexedRoadNetwork) -> Paths:
    """``fast_road.predict_trajectory`` of every vehicle, by ``id``: the controlled ones as arrays."""
    table = network.table
    paths: Paths = {}
    batched = [v for v in vehicles if _batchable(v, network)]
    if batched:
        rows = np.array([table.row[id(v.lane)] for v in batched])
        positions = np.array([v.position for v in batched], dtype=float).reshape(-1, 2)
        start, _ = table.local(rows, positions)
        speed = np.array([v.speed for v in batched], dtype=float)
        along = start[:, None] + speed[:, None] * TIMES[None, :]  # (N, T), as stock's s + v * t
        farthest = along.max(axis=1).tolist()
        routes = [_route_rows(v, network, f) for v, f in zip(batched, farthest, strict=True)]
        kept = np.array([r is not None for r in routes])
        for v in (v for v, k in zip(batched, kept, strict=True) if not k):
            paths[id(v)] = predict_trajectory(v)
        batched = [v for v, k in zip(batched, kept, strict=True) if k]
        routes = [r for r in routes if r is not None]
        along = along[kept]
    if batched:
        points, headings = _walk(table, routes, along)
        for i, v in enumerate(batched):
            paths[id(v)] = points[i], headings[i]
    for v in vehicles:
        if id(v) not in paths:
            paths[id(v)] = predict_trajectory(v)
    return paths


def _walk(table, routes: list[list[int]], along: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, T, 2) and headings (N, T) at longitudinals ``along`` from the start of each route's first lane:
    each longitudinal moves on to the next route lane while it exceeds its lane's length (and a lane is left)."""
    n, t = along.shape
    steps = np.array([len(r) for r in routes])
    padded = np.array([r + [r[-1]] * (steps.max() - len(r)) for r in routes])  # (N, K)
    at = np.zeros((n, t), dtype=np.int64)
    for j in range(steps.max() - 1):
        length = table.length[padded[:, j]][:, None]
        advance = (at == j) & (j + 1 < steps[:, None]) & (along > length)
        along = np.where(advance, along - length, along)
        at += advance
    lanes = padded[np.arange(n)[:, None], at].ravel()
    points = table.centre_at(lanes, along.ravel()).reshape(n, t, 2)
    headings = table.heading_at(lanes, along.ravel()).reshape(n, t)
    return points, headings


def pairs_apart(vehicles: list, paths: Paths) -> np.ndarray:
    """(N, N) ``TownRoad.paths_apart(vehicles[i], vehicles[j])`` for every pair, bit for bit (np.dot's rounding): the
    boxes around the predicted ``paths`` taken at once where all have the same length (TIMES')."""
    points = [paths[id(v)][0] for v in vehicles]
    if len({p.shape for p in points}) == 1:
        stacked = np.stack(points)  # (N, T, 2)
        lo, hi = stacked.min(axis=1), stacked.max(axis=1)
    else:
        lo, hi = np.array([p.min(axis=0) for p in points]), np.array([p.max(axis=0) for p in points])
    gap = np.maximum(np.maximum(lo[None, :, :] - hi[:, None, :], lo[:, None, :] - hi[None, :, :]), 0.0)
    n = len(vehicles)
    squared = dot_rows(gap.reshape(-1, 2), gap.reshape(-1, 2)).reshape(n, n)
    length = np.array([v.LENGTH for v in vehicles], dtype=float)
    return squared > (length * length)[:, None]


def release_yielding(road) -> None:
    """The stock regulation's first loop: a yielding vehicle whose time is up drives on at its lane's limit."""
    for v in road.vehicles:
        if getattr(v, "is_yielding", False):
            if v.yield_timer >= road.YIELD_DURATION * road.REGULATION_FREQUENCY:
                v.target_speed = v.lane.speed_limit
                delattr(v, "color")
                v.is_yielding = False
            else:
                v.yield_timer += 1


def resolve_conflict(road, v1, v2) -> None:
    """The stock regulation's pair loop body: if the two may conflict, the one of lower priority yields."""
    if road.is_conflict_possible(v1, v2):
        yielding = road.respect_priorities(v1, v2)
        if yielding is not None and isinstance(yielding, ControlledVehicle) and not isinstance(yielding, MDPVehicle):
            yielding.color = road.YIELDING_COLOR
            yielding.target_speed = 0
            yielding.is_yielding = True
            yielding.yield_timer = 0
