"""Junctions with any number of arms at any angles: connector lanes between every pair of arms.

Each arm is an outward unit vector; its mouth lies ``half_size`` metres from the centre. A connector
from arm A to arm B leaves A's incoming lane at its mouth and joins B's outgoing lane at its mouth.
The two mouths are mirror images across the bisector of the arms, so one circular arc is tangent to
both lanes (a straight lane between opposite arms). Curb corners between neighbouring arms are arcs
built the same way. ``junction_half_size`` grows the mouths until every arc runs forwards.
"""

from __future__ import annotations

import numpy as np
from highway_env.road.lane import CircularLane, LineType, StraightLane

from urbanexp.platform.geometry import ccw, heading, signed_turn

VEER_ANGLE = np.radians(40.0)  # turns gentler than this count as going straight on


def lateral(u: np.ndarray) -> np.ndarray:
    return np.array([-u[1], u[0]])


def _tangent_arc(p: np.ndarray, u: np.ndarray, q: np.ndarray, v: np.ndarray):
    """Arc leaving p along u and reaching q along v: (centre, radius, start phase, signed sweep), or None."""
    turn = signed_turn(u, v)  # + towards lateral(u)
    if abs(turn) < 1e-9 or abs(abs(turn) - np.pi) < 1e-9:
        return None
    t, _ = np.linalg.solve(np.column_stack([u, -v]), q - p)  # p + t u = q - s v
    if t <= 0.5:  # the lanes meet behind the mouth: the arc would run backwards
        return None
    radius = t / np.tan(abs(turn) / 2)
    centre = p + radius * np.sign(turn) * lateral(u)
    start = heading(p - centre)
    return centre, radius, start, turn


def junction_half_size(arms: list[np.ndarray], half_road: float, offsets: list[float]) -> float:
    """The smallest mouth distance (from half_road + 4 m up) at which every connector and corner arc runs forwards."""
    d = half_road + 4.0
    while d < 200.0:
        ok = True
        for a_in in arms:
            u = -a_in
            for a_out in arms:
                if a_out is a_in or np.allclose(-u, a_out) or np.allclose(u, a_out):
                    continue
                for o in (*offsets, half_road):  # the lanes, and the curb line beyond them
                    p = d * a_in + o * lateral(u)
                    q = d * a_out + o * lateral(a_out)
                    if _tangent_arc(p, u, q, a_out) is None:
                        ok = False
        if ok:
            return d
        d += 1.0
    raise ValueError("no junction geometry fits these arms")


def add_junction(
    builder, name: str, centre: np.ndarray, arms: dict[str, np.ndarray], priorities: dict[str, int], half_size: float
) -> None:
    """Connector lanes for every ordered pair of arms, plus curb corners between neighbouring arms."""
    spec = builder.spec
    none = (LineType.NONE, LineType.NONE)
    for side_in, a_in in arms.items():
        u = -a_in  # heading of traffic entering from this arm
        for side_out, v in arms.items():
            if side_out == side_in:
                continue
            a, b = f"{name}:{side_in}:in", f"{name}:{side_out}:out"
            base = priorities[side_in]
            for o in builder.offsets():
                p = centre + half_size * a_in + o * lateral(u)
                q = centre + half_size * v + o * lateral(v)
                arc = _tangent_arc(p, u, q, v)
                if arc is None:  # opposite arms
                    lane = StraightLane(
                        p,
                        q,
                        width=spec.lane_width,
                        line_types=none,
                        priority=base,
                        speed_limit=spec.junction_speed_limit,
                    )
                    kind = "straight"
                else:
                    arc_centre, radius, start, turn = arc
                    short = turn > 0  # towards the lane side: crosses no oncoming traffic
                    lane = CircularLane(
                        arc_centre,
                        radius,
                        start,
                        start + turn,
                        clockwise=short,
                        width=spec.lane_width,
                        line_types=none,
                        priority=base if short else base - 1,
                        speed_limit=spec.junction_speed_limit,
                    )
                    kind = "straight" if abs(turn) < VEER_ANGLE else ("turn_short" if short else "turn_long")
                builder.net.add_lane(a, b, lane)
            builder.edge(a, b, kind)
    _curb_corners(builder, centre, list(arms.values()), half_size)


def _curb_corners(builder, centre: np.ndarray, arms: list[np.ndarray], half_size: float) -> None:
    w = builder.spec.half_road_width
    order = sorted(arms, key=heading)
    for a1, a2 in zip(order, order[1:] + order[:1], strict=False):
        m1 = centre + half_size * a1 + w * lateral(a1)  # a1's curb on the side facing a2
        m2 = centre + half_size * a2 - w * lateral(a2)
        gap = ccw(heading(a2) - heading(a1))
        arc = None if gap >= np.pi - 1e-9 else _tangent_arc(m1, -a1, m2, a2)
        if arc is None:  # a straight curb across the open side (e.g. the top of a T)
            builder.curbs.append((*m1, *m2))
            continue
        arc_centre, radius, start, turn = arc
        phases = start + np.linspace(0.0, turn, 5)
        pts = arc_centre + radius * np.stack([np.cos(phases), np.sin(phases)], axis=1)
        for p0, p1 in zip(pts[:-1], pts[1:], strict=False):
            builder.curbs.append((*p0, *p1))


def mouth_polygon(centre: np.ndarray, arms: list[np.ndarray], half_size: float, half_road: float) -> np.ndarray:
    """The junction area as a polygon through the arms' mouth corners, in angular order."""
    order = sorted(arms, key=heading)
    points = []
    for a in order:
        points += [centre + half_size * a - half_road * lateral(a), centre + half_size * a + half_road * lateral(a)]
    return np.array(points)
