"""Suite stages: grids, transfer and ablations expand into jobs; bad stages are rejected in one line."""

import pytest

from urbanexp.pipelines.evaluate import episode_seeds
from urbanexp.platform.errors import ConfigError, UnknownNameError
from urbanexp.suites.plan import waves
from urbanexp.suites.suite import load_suite

HEAD = """
name: stages
scenario: {name: town-grid, params: {duration: 10.0}}
optional_agents: [not-yet-an-agent]
jobs:
  - {name: train, kind: train, agent: {name: ppo-gnn}, total_steps: 64, rollout_steps: 16,
     scenario: {randomize: {enabled: true}}}
"""


def load(tmp_path, jobs: str):
    path = tmp_path / "suite.yaml"
    path.write_text(HEAD + jobs)
    return load_suite(str(path))


def test_a_grid_is_one_job_per_cell_and_agents_share_each_cells_episodes(tmp_path):
    suite = load(
        tmp_path,
        "  - {name: g, kind: evaluate, policy_from: [train], agents: [{name: astar}], episodes: 2,\n"
        "     grid: {weather: [rain, fog], severity: 0..2, noise_level: [0, '6..7']}}\n",
    )
    cells = [j for j in suite.jobs if j.group == "g"]
    assert len(cells) == 2 * (2 * 3 * 3)  # two methods x weather x severity x noise
    cell = next(j for j in cells if j.name == "g/astar/weather:fog/severity:2/noise_level:7")
    weather = cell.scenario.params["weather"]
    assert (weather["kind"], weather["severity"]) == ("fog", 2)
    assert cell.scenario.params["noise"]["level"] == {"lidar": 7, "camera": 7, "telemetry": 7}
    assert cell.stage == "grid" and cell.policy_from is None and cell.train_seed == -1
    twin = next(j for j in cells if j.name == "g/train/weather:fog/severity:2/noise_level:7")
    assert twin.policy_from == "train" and twin.train_seed == 0 and twin.depends_on == suite.jobs[0].job_id
    assert episode_seeds(cell) == episode_seeds(twin)  # the same episodes for both agents
    assert len({j.job_id for j in cells}) == len(cells)


def test_conditions_label_their_jobs_and_set_the_weather(tmp_path):
    suite = load(
        tmp_path, "  - {name: c, kind: evaluate, agent: {name: astar}, episodes: 1, grid: {condition: [night]}}\n"
    )
    (job,) = [j for j in suite.jobs if j.group == "c"]
    assert job.condition == "night" and job.scenario.params["weather"]["kind"] == "night"


def test_transfer_runs_on_held_out_towns_under_the_suites_protocol(tmp_path):
    suite = load(
        tmp_path, "  - {name: t, kind: transfer, policy_from: train, towns: [bridge, roundabout-town], episodes: 1}\n"
    )
    jobs = {j.name: j for j in suite.jobs if j.group == "t"}
    assert set(jobs) == {"t/bridge", "t/roundabout-town"}
    bridge = jobs["t/bridge"]
    assert bridge.stage == "transfer" and bridge.scenario.name == "bridge"
    assert bridge.scenario.params["town"]["layout"] == "bridge" and bridge.scenario.params["duration"] == 10.0


def test_an_ablation_trains_each_variant_with_its_switch_and_evaluates_it(tmp_path):
    suite = load(tmp_path, "  - {name: a, kind: ablation, base: train, episodes: 1}\n")
    jobs = {j.name: j for j in suite.jobs if j.group == "a"}
    assert "a/full/train" not in jobs and jobs["a/full"].policy_from == "train"  # full is the base job itself
    assert jobs["a/no-gnn/train"].agent.params == {"use_graph": False}
    assert jobs["a/no-multimodal/train"].agent.params == {"use_camera": False, "use_lidar": False}
    assert jobs["a/no-aux/train"].agent.params == {"use_aux": False}
    assert jobs["a/no-shaping/train"].scenario.params["reward"]["shaping"] is False
    assert jobs["a/no-curriculum/train"].scenario.params["randomize"]["curriculum"] is False
    evaluation = jobs["a/no-gnn"]
    assert (evaluation.stage, evaluation.variant, evaluation.policy_from) == ("ablation", "no-gnn", "a/no-gnn/train")
    assert "randomize" not in evaluation.scenario.params or not evaluation.scenario.params["randomize"]["enabled"]


def test_jobs_for_unregistered_optional_agents_are_left_out_and_recorded(tmp_path):
    suite = load(
        tmp_path,
        "  - {name: t2, kind: train, agent: {name: not-yet-an-agent}, total_steps: 64}\n"
        "  - {name: e, kind: evaluate, policy_from: [train, t2], agents: [{name: not-yet-an-agent}], episodes: 1}\n",
    )
    assert [j.name for j in suite.jobs if j.group == "e"] == ["e/train"]
    assert [(m.job, m.agent) for m in suite.missing] == [
        ("t2", "not-yet-an-agent"),
        ("e", "not-yet-an-agent"),
        ("e", ""),
    ]


def test_policy_jobs_run_alone_and_independent_evaluations_together(tmp_path):
    suite = load(
        tmp_path,
        "  - {name: e1, kind: evaluate, policy_from: train, episodes: 1}\n"
        "  - {name: e2, kind: evaluate, agent: {name: astar}, episodes: 1}\n"
        "  - {name: t2, kind: train, agent: {name: ppo-gnn}, total_steps: 64, after: [e2]}\n"
        "  - {name: e3, kind: evaluate, policy_from: t2, episodes: 1}\n",
    )
    assert [[j.name for j in w] for w in waves(suite.jobs)] == [["train"], ["e1", "e2"], ["t2"], ["e3"]]


@pytest.mark.parametrize(
    "jobs, error, match",
    [
        (
            "  - {name: g, kind: evaluate, agent: {name: astar}, episodes: 1, grid: {wether: [rain]}}\n",
            ConfigError,
            r"unknown grid axis 'wether'; grid axes: weather, severity",
        ),
        (
            "  - {name: g, kind: evaluate, agent: {name: astar}, episodes: 1, grid: {severity: 7..0}}\n",
            ConfigError,
            r"grid.severity: range '7..0' is empty",
        ),
        (
            "  - {name: g, kind: evaluate, agent: {name: astar}, episodes: 1, grid: {severity: []}}\n",
            ConfigError,
            r"grid.severity: has no values",
        ),
        (
            "  - {name: g, kind: evaluate, agent: {name: astar}, episodes: 1, grid: {severity: [9]}}\n",
            ConfigError,
            r"severity must be 0-7, got 9",
        ),
        (
            "  - {name: g, kind: evaluate, agent: {name: astar}, episodes: 1, grid: {condition: [snow]}}\n",
            ConfigError,
            r"unknown condition snow; conditions: sunny, rain, fog, night",
        ),
        (
            "  - {name: g, kind: evalute, agent: {name: astar}, episodes: 1}\n",
            UnknownNameError,
            r"unknown job kind 'evalute'.*Did you mean 'evaluate'",
        ),
        (
            "  - {name: g, kind: train, agent: {name: ppo-gnn}, total_steps: 8, grid: {severity: [1]}}\n",
            ConfigError,
            r"'grid' is not a field of train jobs",
        ),
        (
            "  - {name: t, kind: transfer, agent: {name: astar}, episodes: 1, towns: [town-grid]}\n",
            ConfigError,
            r"towns must be held out, got town-grid",
        ),
        (
            "  - {name: a, kind: ablation, base: train, episodes: 1, variants: [no-gpu]}\n",
            ConfigError,
            r"unknown variant 'no-gpu'",
        ),
        (
            "  - {name: a, kind: ablation, base: nope, episodes: 1}\n",
            ConfigError,
            r"base 'nope' must name an earlier train job",
        ),
        (
            "  - {name: e, kind: evaluate, agent: {name: astar}, episodes: 1, after: [later]}\n",
            ConfigError,
            r"after 'later' must name an earlier job",
        ),
        (
            "  - {name: v, kind: train, agent: {name: ppo-gnn}, total_steps: 8, validation: {towns: [town-grid]}}\n",
            ConfigError,
            r"validation towns must be held out",
        ),
        (
            "  - {name: e, kind: evaluate, agent: {name: astar}, episodes: 1}\n"
            "  - {name: f, kind: evaluate, agent: {name: astar}, episodes: 1}\n",
            ConfigError,
            r"job 'f' is the same job as 'e'",
        ),
    ],
)
def test_bad_stages_are_rejected_in_one_line(tmp_path, jobs, error, match):
    with pytest.raises(error, match=match) as err:
        load(tmp_path, jobs)
    assert "\n" not in str(err.value)


def test_no_curriculum_needs_a_randomized_base(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(
        "name: s\njobs:\n  - {name: t, kind: train, agent: {name: ppo-gnn}, total_steps: 64}\n"
        "  - {name: a, kind: ablation, base: t, episodes: 1, variants: [no-curriculum]}\n"
    )
    with pytest.raises(ConfigError, match="no-curriculum needs a base job that trains with randomize.enabled"):
        load_suite(str(path))


def test_an_adapt_job_runs_once_per_held_out_town_in_that_towns_scenario(tmp_path):
    suite = load(tmp_path, "  - {name: a, kind: adapt, policy_from: train, towns: [bridge, five-way], episodes: 2}\n")
    adapts = {j.name: j for j in suite.jobs if j.kind == "adapt"}
    assert sorted(adapts) == ["a/bridge", "a/five-way"]
    assert {j.scenario.name for j in adapts.values()} == {"bridge", "five-way"}
    assert all(j.depends_on == suite.jobs[0].job_id and j.stage == "adapt" for j in adapts.values())
    assert {j.group for j in adapts.values()} == {"a"} and len({j.job_id for j in adapts.values()}) == 2
    single = load(tmp_path, "  - {name: a, kind: adapt, policy_from: train, towns: [bridge], episodes: 2}\n")
    assert [j.name for j in single.jobs if j.kind == "adapt"] == ["a"]
    with pytest.raises(ConfigError, match=r"towns must be held out, got town-grid"):
        load(tmp_path, "  - {name: a, kind: adapt, policy_from: train, towns: [town-grid], episodes: 2}\n")
