"""The right of way at junctions, defined once: who must give way to whom, and how close in time is too close.

A lane's ``priority`` (highway-env's, which ``RegulatedRoad`` uses to make the background traffic yield) ranks
the lanes that meet in a junction box or at a roundabout's entry. A vehicle about to enter a lane must give way
to every vehicle on a lane of strictly higher priority that crosses or joins its own and that is at the
conflict point, or reaches it within ``YIELD_GAP_TIME`` at its current speed. Entering anyway is a **yield
violation** (envs/episode/right_of_way.py counts them per episode; docs/records.md ``yield_violations``).
The env judges with the simulator's lanes and routes; A* applies the same gap time to what it observes
(agents/astar.py ``gap_time``).
"""

from __future__ import annotations

from collections.abc import Iterable

# [s] a higher-priority vehicle this close in time to the conflict point must be let through first: A*'s
# tuned gap (3.5 s made it time out more often), a little above the background traffic's IDM time headway (1.5 s).
YIELD_GAP_TIME = 2.0
# The town graph's edge kinds of the lanes the rule judges: junction boxes' connectors and roundabouts' entries and
# exits (envs/towns); A* waits for gaps before them.
JUNCTION_LANE_KINDS = ("straight", "turn_short", "turn_long")
PASSED_MARGIN = 1.0  # [m] a vehicle this far past the conflict point has cleared it
CREEP_SPEED = 0.5  # [m/s] below this a vehicle counts as creeping at this speed (a stopped one never arrives)


def arrival_time(remaining: float, speed: float) -> float:
    """Time [s] until a vehicle ``remaining`` metres before a conflict point reaches it at ``speed`` [m/s]:
    0 at or on the point, inf once it is more than PASSED_MARGIN past it."""
    if remaining < -PASSED_MARGIN:
        return float("inf")
    return max(remaining, 0.0) / max(speed, CREEP_SPEED)


def must_give_way(own_priority: int, arrivals: Iterable[tuple[int, float]], gap_time: float = YIELD_GAP_TIME) -> bool:
    """Whether a vehicle entering a lane of ``own_priority`` must wait, given ``(priority, arrival time [s])`` of
    the vehicles on the lanes that conflict with it."""
    return any(priority > own_priority and t <= gap_time for priority, t in arrivals)
