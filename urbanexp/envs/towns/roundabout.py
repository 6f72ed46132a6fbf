"""The roundabout town: a ring around an island, four two-way arms, entries yielding to the ring.

Traffic keeps to the lateral side, so the ring runs with decreasing angle (clockwise in the world
frame, anticlockwise as highway-env draws it, y down): entering and leaving are both turns towards
the lane side. An entry joins ring lane i along an arc of ``entry_radius`` tangent to the arm's lane
and to the ring lane; the exit is its mirror image across the arm's axis. Each lane meets the ring
at its own point, so the ring's lanes start and end at lane-specific angles.
"""

from __future__ import annotations

import numpy as np
from highway_env.road.lane import CircularLane, LineType

from urbanexp.envs.towns.junctions import lateral
from urbanexp.platform.geometry import ccw, heading, unit

ARM_ANGLES = {"E": 0.0, "S": 90.0, "W": 180.0, "N": 270.0}  # [deg] in the world frame
ISLAND_CHORDS = 32


def _fillet(centre: np.ndarray, arm: np.ndarray, side: np.ndarray, offset: float, ring: float, radius: float):
    """Where the lane at ``offset`` on ``side`` of ``arm`` meets ring lane ``ring`` through an arc of ``radius``:
    (mouth distance along the arm, arc centre, point on the ring)."""
    mouth = np.sqrt((ring + radius) ** 2 - (offset + radius) ** 2)
    arc_centre = centre + mouth * arm + (offset + radius) * side
    on_ring = centre + ring * (arc_centre - centre) / np.linalg.norm(arc_centre - centre)
    return mouth, arc_centre, on_ring


def build_roundabout(b):
    spec = b.spec
    w, centre = spec.lane_width, np.zeros(2)
    offsets = b.offsets()
    radii = [spec.ring_radius + (i + 0.5) * w for i in range(spec.ring_lanes)]
    to_ring = [min(j, spec.ring_lanes - 1) for j in range(len(offsets))]
    none = (LineType.NONE, LineType.NONE)
    entry_phase, exit_phase, sources = {}, {}, []
    for name, degrees in ARM_ANGLES.items():
        arm = unit(np.radians(degrees))
        inward_side = lateral(-arm)  # incoming lanes lie on this side of the arm's axis
        fits = [
            _fillet(centre, arm, inward_side, o, radii[to_ring[j]], spec.entry_radius) for j, o in enumerate(offsets)
        ]
        mouth = min(f[0] for f in fits)
        # Incoming: the arm road ends at the nearest mouth; lanes that meet the ring farther out stop short.
        far = centre + (mouth + spec.stub_length) * arm
        shorten = tuple((0.0, -(f[0] - mouth)) for f in fits)
        b.road(f"{name}:source", f"{name}:in", far, centre + mouth * arm, 0, extend=shorten)
        sources.append((f"{name}:source", f"{name}:in"))
        b.road(
            f"{name}:out",
            f"{name}:sink",
            centre + mouth * arm,
            far,
            0,
            extend=tuple((-(f[0] - mouth), 0.0) for f in fits),
        )
        for j, (_, arc_centre, on_ring) in enumerate(fits):
            start = heading(centre + fits[j][0] * arm + offsets[j] * inward_side - arc_centre)
            sweep = ccw(heading(on_ring - arc_centre) - start)
            b.net.add_lane(
                f"{name}:in",
                f"R{name}:entry",
                CircularLane(
                    arc_centre,
                    spec.entry_radius,
                    start,
                    start + sweep,
                    clockwise=True,
                    width=w,
                    line_types=none,
                    priority=1,
                    speed_limit=spec.junction_speed_limit,
                ),
            )
            entry_phase[(name, to_ring[j])] = heading(on_ring - centre)
            # The exit mirrors the entry across the arm's axis.
            mirror_centre = centre + fits[j][0] * arm + (offsets[j] + spec.entry_radius) * lateral(arm)
            ring_point = centre + radii[to_ring[j]] * (mirror_centre - centre) / np.linalg.norm(mirror_centre - centre)
            exit_start = heading(ring_point - mirror_centre)
            b.net.add_lane(
                f"R{name}:exit",
                f"{name}:out",
                CircularLane(
                    mirror_centre,
                    spec.entry_radius,
                    exit_start,
                    exit_start + sweep,
                    clockwise=True,
                    width=w,
                    line_types=none,
                    priority=3,
                    speed_limit=spec.junction_speed_limit,
                ),
            )
            exit_phase[(name, to_ring[j])] = heading(ring_point - centre)
        b.edge(f"{name}:in", f"R{name}:entry", "turn_short")
        b.edge(f"R{name}:exit", f"{name}:out", "turn_short")
    names = list(ARM_ANGLES)
    for k, name in enumerate(names):  # ring pieces, with decreasing angle: past the arm, then on to the next
        previous = names[k - 1]
        for a, b_node, phases in (
            (f"R{name}:exit", f"R{name}:entry", lambda i, name=name: (exit_phase[(name, i)], entry_phase[(name, i)])),
            (
                f"R{name}:entry",
                f"R{previous}:exit",
                lambda i, name=name, previous=previous: (entry_phase[(name, i)], exit_phase[(previous, i)]),
            ),
        ):
            for i, radius in enumerate(radii):
                start, end = phases(i)
                sweep = ccw(start - end)
                b.net.add_lane(
                    a,
                    b_node,
                    CircularLane(
                        centre,
                        radius,
                        start,
                        start - sweep,
                        clockwise=False,
                        width=w,
                        line_types=none,
                        priority=3,
                        speed_limit=spec.junction_speed_limit,
                    ),
                )
            b.edge(a, b_node, "ring")
    phases = np.linspace(0.0, 2 * np.pi, ISLAND_CHORDS + 1)
    island = centre + spec.ring_radius * np.stack([np.cos(phases), np.sin(phases)], axis=1)
    b.curbs.extend((*p, *q) for p, q in zip(island[:-1], island[1:], strict=False))
    outer = spec.ring_radius + spec.ring_lanes * w
    mouth_angle = np.arcsin(min(1.0, (spec.half_road_width + spec.entry_radius) / (outer + spec.entry_radius)))
    for degrees in ARM_ANGLES.values():  # the outer curb between neighbouring arms
        arc = np.radians(degrees) + np.linspace(mouth_angle, np.pi / 2 - mouth_angle, 6)
        pts = centre + outer * np.stack([np.cos(arc), np.sin(arc)], axis=1)
        b.curbs.extend((*p, *q) for p, q in zip(pts[:-1], pts[1:], strict=False))
    # Not a junction box: its lanes cover the drivable area, and the island must stay off the road.
    return b.town(sources)
