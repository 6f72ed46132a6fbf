"""What a train job's demonstrations must satisfy: which fields name them, and whether its agent can use them.

An offline learner (``learns_from_demos``: bc, resnet-sl) names exactly one source (``demos_from``, a demos job,
or ``demos_dir``, a folder of `urbanexp demos collect`) and has no env-step budget; an online learner names at
most one, only if it warm-starts from them (``warm_starts_from_demos``), and must name one when its resolved
config keeps them in its loss (``demo_loss_coef``).
"""

from __future__ import annotations

from urbanexp.agents import AGENTS, AgentSpec
from urbanexp.platform.config import from_dict, require
from urbanexp.suites.jobs import JobConfig


def check_demo_sources(job: JobConfig, agent_class, where: str) -> None:
    """The source fields of ``job`` against its agent class (None: not registered, checked elsewhere)."""
    if agent_class is not None and agent_class.learns_from_demos:
        require(
            (job.demos_from is None) != (job.demos_dir is None),
            where,
            f"agent '{job.agent.name}' learns from demonstrations: give exactly one of 'demos_from' (a demos job) "
            "or 'demos_dir' (a folder of `urbanexp demos collect`)",
        )
        require(job.total_steps == 0, where, f"agent '{job.agent.name}' trains on demos: its budget is in its params")
        return
    require(
        job.demos_from is None or job.demos_dir is None,
        where,
        "give at most one of 'demos_from' (a demos job) and 'demos_dir' (a folder of `urbanexp demos collect`)",
    )
    names_demos = job.demos_from is not None or job.demos_dir is not None
    require(
        not names_demos or agent_class is None or agent_class.warm_starts_from_demos,
        where,
        f"agent '{job.agent.name}' learns online and cannot start from demonstrations; agents that can: "
        f"{', '.join(n for n in AGENTS.names() if AGENTS.get(n).warm_starts_from_demos)}",
    )


def check_demo_loss(job: JobConfig, agent: AgentSpec | None, where: str) -> None:
    """A demonstration loss in ``agent``'s resolved config (validated; None: left out) needs a source."""
    config = from_dict(AGENTS.get(agent.name).config_class, agent.params, where) if agent else None
    coef = getattr(config, "demo_loss_coef", 0)  # as resolved: a plugin's config may default it above 0
    require(
        not coef or job.demos_from or job.demos_dir,
        where,
        f"agent param demo_loss_coef {coef} needs demonstrations: name 'demos_from' (a demos job) or 'demos_dir' "
        "in the job, or set demo_loss_coef to 0",
    )
