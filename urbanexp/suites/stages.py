"""The suite's stages: how a job of each kind in a suite file expands into resolved jobs (``expand_<kind>``,
named by its JobKind in suites/kinds.py).

``train`` trains a policy (with optional early stopping on held-out towns); ``demos`` records an expert's
episodes; ``evaluate`` runs seeded episodes, one job per cell of an optional ``grid``; ``transfer`` evaluates
on held-out towns; ``ablation`` trains variants of a train job with switches overridden and evaluates each;
``adapt`` fine-tunes a trained policy in held-out towns.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from urbanexp.agents import AGENTS, AgentSpec, validate_agent_spec
from urbanexp.agents.adaptation import AdaptConfig, fine_tunable
from urbanexp.envs import ScenarioSpec
from urbanexp.envs.config import HELD_OUT_TOWNS
from urbanexp.platform.config import deep_merge, from_dict, require, to_dict
from urbanexp.suites.demo_sources import check_demo_loss, check_demo_sources
from urbanexp.suites.grid import grid_cells
from urbanexp.suites.jobs import (
    MAX_EPISODES,
    MAX_ROLLOUT_STEPS,
    MAX_TOTAL_STEPS,
    Context,
    JobConfig,
    JobSpec,
    ValidationConfig,
    ValidationSpec,
    check_scenario_name,
    job_scenario,
    scheduled_curriculum,
    within,
)


@dataclass(frozen=True)
class Variant:
    """An ablation: overrides of the base job's agent params and of its training scenario's params."""

    agent: dict[str, Any]
    scenario: dict[str, Any]


VARIANTS = {
    "full": Variant({}, {}),
    "no-gnn": Variant({"use_graph": False}, {}),
    "no-multimodal": Variant({"use_camera": False, "use_lidar": False}, {}),
    "no-aux": Variant({"use_aux": False}, {}),
    "no-shaping": Variant({}, {"reward": {"shaping": False}}),
    "no-curriculum": Variant({}, {"randomize": {"curriculum": False}}),
}


Method = tuple[str, AgentSpec, JobSpec | None]  # (label, agent, the train job whose policy it runs)


def methods(job: JobConfig, ctx: Context, stage: str, where: str) -> tuple[list[Method], int]:
    """The agents and trained policies a job evaluates (those registered), and how many it names."""
    agents = ([job.agent] if job.agent else []) + list(job.agents)
    policies = [job.policy_from] if isinstance(job.policy_from, str) else list(job.policy_from or ())
    require(agents or policies, where, f"a {job.kind} job needs 'agent', 'agents' or 'policy_from'")
    labels = [a.name for a in agents] + policies
    dupes = sorted({n for n in labels if labels.count(n) > 1})
    require(not dupes, where, f"each agent and policy may be named once, repeated: {', '.join(dupes)}")
    out: list[Method] = []
    for named in agents:
        agent = ctx.agent(named, job.name, stage, where)
        if agent is not None:
            out.append((named.name, agent, None))
    for name in policies:
        upstream = ctx.policy(name, job.name, stage, where)
        if upstream is not None:
            out.append((name, upstream.agent, upstream))
    return out, len(labels)


def job_name(*parts: str) -> str:
    return "/".join(p for p in parts if p)


def eval_spec(
    ctx: Context,
    name: str,
    job: JobConfig,
    stage: str,
    method: Method,
    scenario: ScenarioSpec,
    where: str,
    variant: str = "",
    condition: str = "",
) -> JobSpec:
    _, agent, upstream = method
    return JobSpec(
        name=name,
        kind="evaluate",
        agent=agent,
        scenario=job_scenario(scenario, f"{where}.scenario"),
        seed=ctx.seed,  # every evaluation runs the suite's episode seeds: agents face the same episodes
        workers=ctx.workers,
        envs_per_worker=ctx.envs_per_worker,
        episodes=job.episodes,
        deterministic=job.deterministic,
        policy_from=upstream.name if upstream else None,
        depends_on=upstream.job_id if upstream else None,
        stage=stage,
        variant=variant,
        condition=condition,
        train_seed=upstream.seed if upstream else -1,
        group=job.name,
    )


def job_spec(
    ctx: Context, job: JobConfig, kind: str, agent: AgentSpec, scenario: ScenarioSpec, where: str, **fields
) -> JobSpec:
    """A resolved job of the suite-file ``job`` that runs as ``kind``: its name, the suite's workers, the job's
    seed (or the suite's) and ``scenario`` resolved, and the kind's own ``fields``."""
    return JobSpec(
        name=job.name,
        kind=kind,
        agent=agent,
        scenario=job_scenario(scenario, f"{where}.scenario"),
        seed=ctx.seed if job.seed is None else job.seed,
        workers=ctx.workers,
        envs_per_worker=ctx.envs_per_worker,
        group=job.name,
        **fields,
    )


def expand_train(job: JobConfig, ctx: Context, where: str) -> list[JobSpec]:
    require(job.agent is not None, where, "a train job needs an agent")
    agent_class = AGENTS.get(job.agent.name) if job.agent.name in AGENTS else None
    check_demo_sources(job, agent_class, where)
    if agent_class is None or not agent_class.learns_from_demos:
        within(job.total_steps, MAX_TOTAL_STEPS, where, "total_steps")
        within(job.rollout_steps, MAX_ROLLOUT_STEPS, where, "rollout_steps")
    require(job.seed is None or job.seed >= 0, where, f"seed must be a non-negative integer, got {job.seed}")
    agent = ctx.agent(job.agent, job.name, "train", where)
    check_demo_loss(job, agent, where)
    if agent is None:
        ctx.missing_policies.add(job.name)
        return []
    require(
        AGENTS.get(job.agent.name).trainable,
        where,
        f"agent '{job.agent.name}' does not learn; "
        f"trainable agents: {', '.join(n for n in AGENTS.names() if AGENTS.get(n).trainable)}",
    )
    demos = ctx.jobs.get(job.demos_from) if job.demos_from else None
    if job.demos_from is not None:
        found = [n for n, j in ctx.jobs.items() if j.kind == "demos"]
        require(
            demos is not None and demos.kind == "demos",
            where,
            f"demos_from '{job.demos_from}' must name an earlier demos job; demos jobs so far: "
            f"{', '.join(found) or '(none)'}",
        )
    scenario = ctx.suite_scenario(job.scenario)
    steps_per_env = job.total_steps // (ctx.workers * ctx.envs_per_worker)
    scenario = scheduled_curriculum(scenario, steps_per_env, f"{where}.scenario")
    validation = None
    if job.validation is not None:
        v: ValidationConfig = job.validation
        for town in v.towns:
            check_scenario_name(town)
        scenarios = {t: job_scenario(ctx.town_scenario(t, v.scenario), f"{where}.validation") for t in v.towns}
        validation = ValidationSpec(**{f.name: getattr(v, f.name) for f in dataclasses.fields(v)}, scenarios=scenarios)
    require(job.policy_lag in (0, 1), where, f"policy_lag must be 0 or 1, got {job.policy_lag}")
    fields = {"total_steps": job.total_steps, "rollout_steps": job.rollout_steps if job.total_steps else 0}
    fields["policy_lag"] = job.policy_lag
    fields.update(depends_on=demos.job_id if demos else None, demos_from=job.demos_from)
    fields["demos_dir"] = str(Path(job.demos_dir).resolve()) if job.demos_dir else None
    return [job_spec(ctx, job, "train", agent, scenario, where, stage="train", validation=validation, **fields)]


def expand_demos(job: JobConfig, ctx: Context, where: str) -> list[JobSpec]:
    """Expert episodes recorded as a demonstration dataset (pipelines/demos.py) for the agents that imitate."""
    within(job.episodes, MAX_EPISODES, where, "episodes")
    require(job.agent is not None, where, "a demos job needs an (expert) agent")
    require(job.seed is None or job.seed >= 0, where, f"seed must be a non-negative integer, got {job.seed}")
    agent = ctx.agent(job.agent, job.name, "demos", where)
    if agent is None:
        return []
    scenario = ctx.suite_scenario(job.scenario)
    fields = {"episodes": job.episodes, "deterministic": job.deterministic, "stage": "demos"}
    return [job_spec(ctx, job, "demos", agent, scenario, where, **fields)]


def expand_evaluate(job: JobConfig, ctx: Context, where: str) -> list[JobSpec]:
    within(job.episodes, MAX_EPISODES, where, "episodes")
    stage = "grid" if job.grid else "evaluate"
    cells = grid_cells(job.grid, f"{where}.grid") if job.grid else [("", {}, "")]
    found, named = methods(job, ctx, stage, where)
    specs = []
    for method in found:
        for label, overrides, condition in cells:
            name = job_name(job.name, method[0] if named > 1 else "", label)
            scenario = ctx.suite_scenario(job.scenario, overrides)
            specs.append(
                eval_spec(ctx, name, job, stage, method, scenario, f"{where} cell {label or '-'}", condition=condition)
            )
    return specs


def check_towns(towns, where: str) -> None:
    """Transfer and adapt towns: registered, held out from training, each named once."""
    for town in towns:
        check_scenario_name(town)
    bad = [t for t in towns if t not in HELD_OUT_TOWNS]
    require(
        not bad,
        f"{where}.towns",
        f"towns must be held out, got {', '.join(bad)}; held-out towns: {', '.join(HELD_OUT_TOWNS)}",
    )
    require(len(set(towns)) == len(towns), f"{where}.towns", "each town may be named once")


def expand_transfer(job: JobConfig, ctx: Context, where: str) -> list[JobSpec]:
    within(job.episodes, MAX_EPISODES, where, "episodes")
    towns = job.towns or HELD_OUT_TOWNS
    check_towns(towns, where)
    found, named = methods(job, ctx, "transfer", where)
    return [
        eval_spec(
            ctx,
            job_name(job.name, m[0] if named > 1 else "", town),
            job,
            "transfer",
            m,
            ctx.town_scenario(town, job.scenario),
            f"{where} town {town}",
        )
        for m in found
        for town in towns
    ]


def expand_ablation(job: JobConfig, ctx: Context, where: str) -> list[JobSpec]:
    require(job.base is not None, where, "an ablation job needs 'base': the train job whose variants it trains")
    within(job.episodes, MAX_EPISODES, where, "episodes")
    variants = job.variants or tuple(VARIANTS)
    unknown = [v for v in variants if v not in VARIANTS]
    require(
        not unknown,
        f"{where}.variants",
        f"unknown variant '{unknown[0] if unknown else ''}'; variants: {', '.join(VARIANTS)}",
    )
    require(len(set(variants)) == len(variants), f"{where}.variants", "each variant may be named once")
    require(
        all(s >= 0 for s in job.seeds) and len(set(job.seeds)) == len(job.seeds),
        f"{where}.seeds",
        "seeds must be distinct non-negative integers",
    )
    base = ctx.policy(job.base, job.name, "ablation", where, key="base")
    if base is None:
        return []
    require(base.kind == "train" and base.stage == "train", f"{where}.base", f"'{job.base}' is not a train job")
    if "no-curriculum" in variants:
        require(
            base.scenario.resolve(where).randomize.enabled,
            f"{where}.variants",
            f"no-curriculum needs a base job that trains with randomize.enabled ('{job.base}' does not): the "
            "curriculum is the randomized sampler's",
        )
    seeds = job.seeds or (base.seed,)
    evaluation = ctx.suite_scenario(job.scenario)
    specs: list[JobSpec] = []
    for seed in seeds:
        for name in variants:
            prefix = job_name(job.name, name, f"seed{seed}" if len(seeds) > 1 else "")
            policy = base
            if not (name == "full" and seed == base.seed):
                variant = VARIANTS[name]
                agent = AgentSpec(base.agent.name, deep_merge(base.agent.params, variant.agent))
                validate_agent_spec(agent, f"{where}.variants.{name}.agent")
                scenario = ScenarioSpec(base.scenario.name, deep_merge(base.scenario.params, variant.scenario))
                policy = dataclasses.replace(
                    base,
                    name=f"{prefix}/train",
                    group=job.name,
                    stage="ablation",
                    variant=name,
                    seed=seed,
                    agent=agent,
                    scenario=job_scenario(scenario, f"{where}.{name}"),
                    after=(),
                )
                specs.append(policy)
            method = (name, policy.agent, policy)
            specs.append(eval_spec(ctx, prefix, job, "ablation", method, evaluation, where, variant=name))
    return specs


def expand_adapt(job: JobConfig, ctx: Context, where: str) -> list[JobSpec]:
    """A trained policy taken to each held-out town of ``towns`` (one job each, named ``<job>/<town>`` when there
    are several), or without towns to the suite's scenario with the job's overrides, and fine-tuned there from
    a prioritized replay buffer (the paper's Eq. 12, pipelines/adapt.py)."""
    within(job.episodes, MAX_EPISODES, where, "episodes")
    require(isinstance(job.policy_from, str), where, "an adapt job takes its policy from one train job: policy_from")
    upstream = ctx.policy(job.policy_from, job.name, "adapt", where)
    if upstream is None:
        return []
    require(
        fine_tunable(AGENTS.get(upstream.agent.name)),
        where,
        f"policy_from '{job.policy_from}' trains '{upstream.agent.name}', which cannot be fine-tuned with the PPO "
        "loss; adapt a ppo-gnn or sota-drl policy (or another agent built on ppo-gnn's learner)",
    )
    fields = {"episodes": job.episodes, "deterministic": job.deterministic, "stage": "adapt"}
    fields.update(policy_from=upstream.name, depends_on=upstream.job_id, train_seed=upstream.seed)
    fields["adapt"] = to_dict(from_dict(AdaptConfig, job.adapt, f"{where}.adapt"))
    if not job.towns:
        return [job_spec(ctx, job, "adapt", upstream.agent, ctx.suite_scenario(job.scenario), where, **fields)]
    check_towns(job.towns, where)
    return [
        dataclasses.replace(
            job_spec(
                ctx,
                job,
                "adapt",
                upstream.agent,
                ctx.town_scenario(town, job.scenario),
                f"{where} town {town}",
                **fields,
            ),
            name=job_name(job.name, "" if len(job.towns) == 1 else town),
        )
        for town in job.towns
    ]
