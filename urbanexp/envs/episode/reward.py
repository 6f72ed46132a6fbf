"""The reward of the paper's Eq. 7: four named terms (efficiency, safety, comfort, legality), weighted.

Each term is computed per policy step from what the env measured in it; ``RewardConfig`` holds the
weights and the arrival bonus and failure penalty. The env logs the terms one by one in
``info["rewards"]``.
"""

from __future__ import annotations

from urbanexp.envs.config import RewardConfig

JERK_SCALE = 20.0  # [m/s³] of jerk that costs as much comfort as a full-range steering change


def jerk(acceleration: float, last_acceleration: float | None, dt: float) -> float:
    """|da/dt| [m/s³] between two consecutive policy steps; 0 on an episode's first step (no previous step)."""
    return 0.0 if last_acceleration is None else abs(acceleration - last_acceleration) / dt


def reward_terms(
    config: RewardConfig,
    *,
    progress_delta: float,
    progress_scale: float,
    arrived: bool,
    failed: bool,
    near_miss: bool,
    steering_change: float,
    jerk: float,
    speed_ratio: float,
    wrong_way: bool,
    yield_violation: bool = False,
) -> dict[str, float]:
    """The four unweighted terms of one step.

    ``progress_delta`` [m]: how much the road distance to the goal shrank (towns/route.py ``GoalDistance``, a
    potential independent of the current plan), capped at the distance driven, over ``progress_scale`` [m]
    (the distance at the speed limit in one step), and with ``config.progress_at_limit`` at most 1;
    ``steering_change`` as a share of the steering range; ``speed_ratio`` speed over the limit;
    ``yield_violation``: the ego entered a junction without giving way in this step (platform/right_of_way.py).
    Without ``config.shaping`` only the sparse outcome is paid: the arrival bonus and the failure penalty.
    """
    if not config.shaping:
        return {
            "efficiency": config.arrival_bonus * arrived,
            "safety": -config.collision_penalty * failed,
            "comfort": 0.0,
            "legality": 0.0,
        }
    progress = progress_delta / progress_scale
    if config.progress_at_limit:
        progress = min(progress, 1.0)
    return {
        "efficiency": progress + config.arrival_bonus * arrived,
        "safety": -config.collision_penalty * failed - 1.0 * near_miss,
        "comfort": -(abs(steering_change) + jerk / JERK_SCALE),
        "legality": -(max(speed_ratio - 1.0, 0.0) + float(wrong_way) + config.yield_violation * yield_violation),
    }


def weighted_reward(config: RewardConfig, terms: dict[str, float]) -> float:
    """Eq. 7: the weighted sum of the four terms."""
    return (
        config.efficiency * terms["efficiency"]
        + config.safety * terms["safety"]
        + config.comfort * terms["comfort"]
        + config.legality * terms["legality"]
    )
