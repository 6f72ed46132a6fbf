"""`urbanexp run-suite SUITE --plan`: the job graph and its cost, with nothing run and nothing written."""

import pytest
import yaml
from typer.testing import CliRunner

from urbanexp.cli import app
from urbanexp.platform.demos import episode_summaries
from urbanexp.suites.plan import (
    FIT_S_PER_STEP_PASS,
    SLOW_DAY_FACTOR,
    clock,
    demo_steps,
    fit_passes,
    format_plan,
    job_cost,
)
from urbanexp.suites.suite import load_suite


def test_the_paper_plan_prints_the_graph_and_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    uri = f"sqlite:///{tmp_path / 'store.db'}"
    result = CliRunner().invoke(app, ["run-suite", "paper", "--plan", "--tracking-uri", uri, "--cluster-cpus", "32"])
    assert result.exit_code == 0, result.output
    out = result.output
    assert "demos-astar [demos]: 800,000 env steps" in out and "train-ppo-gnn-seed0 [train]: " in out
    assert "critical path on 32 CPUs: " in out and "CPUs busy on 32 CPUs: " in out
    for agent in ("ppo-gnn", "hrl", "sota-drl", "bc", "resnet-sl"):  # every learning agent over three seeds
        assert all(f"train-{agent}-seed{seed} [train]: " in out for seed in range(3)), agent
    assert "adapt-ppo-gnn-seed2 [adapt]: " in out and "demos-astar [demos]: " in out
    assert "weather-noise [grid]: " in out and "density [grid]: " in out and "transfer [transfer]: " in out
    assert "estimated wall time: ~" in out and "on a 32-CPU Ray cluster" in out
    assert list(tmp_path.iterdir()) == []  # no store, no artifacts, no report


def test_a_plan_gives_the_slow_day_estimate_beside_its_own():
    out = format_plan(load_suite("town-ppo"), here=2, cluster=64)
    estimate = out.splitlines()[-1]
    here, slow = (text.split(" ")[0] for text in estimate.split("~")[1:3])
    seconds = lambda t: sum(int(x) * 60**i for i, x in enumerate(reversed(t.split(":"))))  # noqa: E731
    assert abs(seconds(slow) - SLOW_DAY_FACTOR * seconds(here)) <= SLOW_DAY_FACTOR  # rounding to the second
    assert f"on a day as slow as the slowest measured, {SLOW_DAY_FACTOR:g}x)" in estimate


def test_a_plan_costs_jobs_from_their_budgets(tmp_path):
    suite = load_suite("smoke")
    train = next(j for j in suite.jobs if j.name == "train-ppo-gnn")
    assert job_cost(train, 2).steps >= train.total_steps
    main = next(j for j in suite.jobs if j.name == "main/astar")
    assert job_cost(main, 2).steps == main.episodes * 10 * 5  # episodes x 10 s x 5 Hz at most
    assert clock(3725) == "1:02:05"


def test_a_warm_start_and_an_offline_fit_are_costed_by_their_passes():
    suite = load_suite("town-ppo-warm")
    jobs = {j.name: j for j in suite.jobs}
    train, plain = jobs["train-ppo-gnn-seed0"], load_suite("town-ppo").jobs[0]
    fit_steps = demo_steps(suite.jobs)
    assert fit_steps == {f"train-ppo-gnn-seed{i}": 25_200 for i in range(3)}  # 120 episodes x 300 steps x 0.7
    assert fit_passes(train) == 10 and fit_passes(plain) == 0  # PPOConfig.warm_start_epochs; none without demos
    fit_s = 10 * 25_200 * FIT_S_PER_STEP_PASS["ppo-gnn"]
    assert job_cost(train, 2, 25_200).cpu_seconds == pytest.approx(job_cost(plain, 2).cpu_seconds + fit_s)
    plan = format_plan(suite, 2, 64)
    assert "train-ppo-gnn-seed0 [train]: 10 passes over ~25,200 demonstration steps, then 102,400 env steps" in plan
    assert "train-ppo-gnn-seed0 [train]: 102,400 env steps (" in format_plan(load_suite("town-ppo"), 2, 64)
    quick = load_suite("quick")
    bc = next(j for j in quick.jobs if j.name == "train-bc")
    assert fit_passes(bc) == 20 and job_cost(bc, 2, 1000).cpu_seconds == pytest.approx(20 * 1000 * 4.6e-4)
    assert "train-bc [train]: up to 20 passes over ~6,300 demonstration steps; after demos-astar" in format_plan(
        quick, 2, 64
    )


def test_a_demos_dir_is_costed_by_the_steps_it_holds_and_named_while_empty(tmp_path, write_demos):
    from urbanexp.envs import make_env

    envs = [make_env("straight-road") for _ in range(2)]
    write_demos(envs, tmp_path / "demos", range(2))
    steps = sum(e["steps"] for e in episode_summaries(tmp_path / "demos"))
    job = {"name": "p", "kind": "train", "agent": {"name": "ppo-gnn"}, "total_steps": 8}
    collected = _suite(tmp_path, {**job, "demos_dir": str(tmp_path / "demos")})
    assert steps > 0 and demo_steps(collected.jobs) == {"p": steps}
    assert f"p [train]: 10 passes over ~{steps:,} demonstration steps, then 8 env steps" in format_plan(
        collected, 2, 64
    )
    not_yet = _suite(tmp_path, {**job, "demos_dir": str(tmp_path / "none")})
    assert demo_steps(not_yet.jobs) == {"p": None}
    assert f"p [train]: 10 passes over {tmp_path / 'none'} (not collected yet), then 8 env steps" in format_plan(
        not_yet, 2, 64
    )


def _suite(tmp_path, job):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({"name": "s", "scenario": {"name": "straight-road"}, "jobs": [job]}))
    return load_suite(str(path))


def test_the_schedule_model_places_jobs_as_they_fit_on_a_toy_graph():
    from urbanexp.agents import AgentSpec
    from urbanexp.envs import ScenarioSpec
    from urbanexp.suites.jobs import JobSpec
    from urbanexp.suites.schedule_model import simulate

    def job(name, kind="train", workers=1, after=(), episodes=0):
        return JobSpec(name, kind, AgentSpec("ppo-gnn"), ScenarioSpec(), 0, workers, 1, episodes=episodes, after=after)

    # a: 2 CPUs for 10 s, b: 1 CPU for 4 s, c: 2 CPUs for 5 s after b, e: an evaluation of a, 12 CPU-s in 6 chunks
    jobs = [
        job("a", workers=2),
        job("b"),
        job("c", workers=2, after=("b",)),
        job("e", "evaluate", after=("a",), episodes=6),
    ]
    seconds = {"a": 10.0, "b": 4.0, "c": 5.0, "e": 12.0}
    schedule = simulate(jobs, 3, 0, lambda j: seconds[j.name], lambda j: j.episodes)
    when = {s.job.name: (s.start, s.end) for s in schedule.slots}
    # a and b start at once (3 CPUs); when b ends c (2 CPUs) does not fit beside a and waits; at 10 s a ends, c starts
    # on 2 of its CPUs and e on the one left (12 CPU-s on 1 CPU: Ray adds no CPUs to a job's running tasks later)
    assert when == {"a": (0, 10), "b": (0, 4), "c": (10, 15), "e": (10, 22)}
    assert schedule.seconds == 22
    assert [s.job.name for s in schedule.critical_path()] == ["a", "e"]
    busy = (4 * 3 + 6 * 2 + 5 * 3 + 7 * 1) / (22 * 3)  # CPU-s in use over the run
    assert schedule.utilisation() == pytest.approx(busy)
    with pytest.raises(Exception, match="asks for 2 CPUs and 0 GPUs, the planned cluster has 1 CPUs"):
        simulate(jobs, 1, 0, lambda j: seconds[j.name], lambda j: j.episodes)
