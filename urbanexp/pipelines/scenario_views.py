"""What the ``urbanexp scenarios`` commands show: the registry as rows, a resolved config, pictures."""

from __future__ import annotations

from pathlib import Path

from urbanexp.agents import AgentSpec, build_agent
from urbanexp.envs import SCENARIOS, ScenarioSpec, make_env
from urbanexp.envs.tools.render import frame, render_town, save_gif
from urbanexp.pipelines.rollout import RolloutLoop
from urbanexp.platform.config import to_dict
from urbanexp.platform.errors import ConfigError


def scenario_rows() -> list[dict[str, str]]:
    rows = []
    for name in SCENARIOS.names():
        c = ScenarioSpec(name).resolve()
        t = c.town
        size = {
            "grid": f"{t.rows}x{t.cols} junctions, {t.block_length:g} m blocks",
            "straight": f"{t.straight_length:g} m road",
            "bridge": f"{t.bridge_length:g} m one-lane span",
            "roundabout": f"{t.ring_lanes}-lane ring, {t.ring_radius:g} m island",
            "mixed": f"3 junctions {t.block_length:g} m apart",
        }.get(t.layout, f"arms of {t.stub_length:g} m")
        r = c.randomize
        if r.enabled:
            rows.append(
                {
                    "name": name,
                    "family": "randomized",
                    "parameters": f"each episode from {', '.join(r.towns)}; traffic {r.traffic_density[0]:g}-"
                    f"{r.traffic_density[1]:g}/km; {', '.join(r.weather)} up to severity "
                    f"{r.max_severity}; noise up to {r.max_noise_level}; curriculum "
                    f"{'on' if r.curriculum else 'off'}",
                }
            )
            continue
        rows.append(
            {
                "name": name,
                "family": t.layout,
                "parameters": f"{size}, {t.lanes_per_direction} lanes/direction, traffic {c.traffic_density:g}/km, "
                f"obstacles {c.obstacle_density:g}/km, {c.weather.kind} {c.weather.severity}, "
                f"{c.duration:g} s",
            }
        )
    return rows


def scenario_config(name: str, params: dict | None = None) -> dict:
    return to_dict(ScenarioSpec(name, params or {}).resolve())


def render(
    name: str, seed: int, out: str, agent: str | None = None, steps: int = 300, params: dict | None = None
) -> Path:
    """A PNG of the scenario at reset, or (with ``agent``, to a .gif) an episode driven by that agent."""
    spec = ScenarioSpec(name, params or {})
    spec.resolve()  # validate before building anything
    suffix = Path(out).suffix.lower()
    if agent is None:
        if suffix != ".png":
            raise ConfigError(f"--out '{out}': a town picture is written as .png (use --agent NAME for a .gif)")
        env = make_env(spec)
        env.reset(seed=seed)
        return render_town(env, out, f"{name}, seed {seed}")
    if suffix != ".gif":
        raise ConfigError(f"--out '{out}': an episode is written as .gif")
    if steps <= 0:
        raise ConfigError(f"--steps must be a positive integer, got {steps}")
    env = make_env(spec)
    policy = build_agent(AgentSpec(agent), env.observation_space, env.action_space, seed=seed)
    loop = RolloutLoop([env], policy, iter([seed]))
    frames = [frame(env, f"{name}, seed {seed}, {agent}: t = 0.0 s")]
    for _ in range(steps):
        step = loop.step(deterministic=True)  # the loop's only seed is used up: the env keeps its last state
        ending = f" ({step.finished[0].termination})" if step.finished else ""
        frames.append(frame(env, f"{name}, seed {seed}, {agent}: t = {env.unwrapped.time:.1f} s{ending}"))
        if step.finished:
            break
    return save_gif(frames, out)
