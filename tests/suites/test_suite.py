import pytest

from urbanexp.platform.config import stable_id, to_dict
from urbanexp.platform.errors import ConfigError, UnknownNameError
from urbanexp.suites.suite import load_suite, shipped_suites

SUITE = """
name: tiny
scenario: {name: town-grid}
jobs:
  - {name: train, kind: train, agent: {name: ppo-gnn}, total_steps: 64, rollout_steps: 16}
  - {name: eval, kind: evaluate, policy_from: train, episodes: 2}
"""


def write(tmp_path, text):
    path = tmp_path / "suite.yaml"
    path.write_text(text)
    return str(path)


def test_cores_that_compute_the_same_episodes_give_a_job_one_id(tmp_path):
    """vector and fast (tests/envs/sim/test_vector_core.py: bit for bit) share an id; the checking core stock not."""
    ids = {}
    for core in ("fast", "vector", "stock"):
        text = SUITE.replace("{name: town-grid}", f"{{name: town-grid, params: {{simulation_core: {core}}}}}")
        ids[core] = [j.job_id for j in load_suite(write(tmp_path, text)).jobs]
    default = [j.job_id for j in load_suite(write(tmp_path, SUITE)).jobs]
    assert ids["fast"] == ids["vector"] == default and ids["stock"] != default
    evaluate = load_suite(write(tmp_path, SUITE)).jobs[1]
    assert evaluate.scenario.params["simulation_core"] == "vector"  # what the job runs on and logs


@pytest.mark.parametrize("name", shipped_suites())
def test_shipped_suites_load(name):
    suite = load_suite(name)
    assert suite.name == name and suite.jobs


def test_job_ids_are_stable_and_the_eval_job_depends_on_its_train_job(tmp_path):
    a, b = load_suite(write(tmp_path, SUITE)), load_suite(write(tmp_path, SUITE))
    assert [j.job_id for j in a.jobs] == [j.job_id for j in b.jobs]
    train, evaluate = a.jobs
    assert evaluate.depends_on == train.job_id and evaluate.agent == train.agent
    assert train.iterations == 2  # 64 steps / (16 steps x 2 workers x 1 env)
    changed = load_suite(write(tmp_path, SUITE.replace("total_steps: 64", "total_steps: 128")))
    assert changed.jobs[0].job_id != train.job_id and changed.jobs[1].job_id != evaluate.job_id


def test_scenario_params_are_resolved_into_the_job(tmp_path):
    suite = load_suite(write(tmp_path, SUITE.replace("{name: town-grid}", "{name: town-grid, params: {duration: 9}}")))
    assert suite.jobs[0].scenario.params["duration"] == 9.0
    assert suite.jobs[0].scenario.params["town"]["block_length"] == 150.0


@pytest.mark.parametrize(
    "text, error, match",
    [
        (
            SUITE.replace("total_steps: 64", "total_steps: 0"),
            ConfigError,
            "total_steps must be an integer 1-1,000,000,000, got 0",
        ),
        (SUITE.replace("episodes: 2", "episodes: -3"), ConfigError, "episodes must be an integer 1-1,000,000, got -3"),
        (SUITE.replace("{name: ppo-gnn}", "{name: ppo-gnm}"), UnknownNameError, "unknown agent 'ppo-gnm'"),
        (SUITE.replace("{name: town-grid}", "{name: town-gird}"), UnknownNameError, "unknown scenario 'town-gird'"),
        (SUITE.replace("name: tiny", "name: tiny\nworkerz: 3"), ConfigError, "unknown config key 'suite.workerz'"),
        (SUITE.replace("{name: ppo-gnn}", "{name: ppo-gnn, params: {lr: 1}}"), ConfigError, "unknown config key .*lr"),
        (SUITE.replace("policy_from: train", "policy_from: nope"), ConfigError, "policy_from 'nope'"),
        (SUITE + "  - {name: x, kind: train, agent: {name: astar}, total_steps: 5}\n", ConfigError, "does not learn"),
        ("name: [unclosed", ConfigError, "not valid YAML at line 1"),
        (SUITE + "  - {name: b, kind: train, agent: {name: bc}}\n", ConfigError, "give exactly one of 'demos_from'"),
        (
            SUITE + "  - {name: b, kind: train, agent: {name: bc}, demos_from: train}\n",
            ConfigError,
            "earlier demos job",
        ),
        (SUITE + "  - {name: d, kind: demos, episodes: 2}\n", ConfigError, "a demos job needs an"),
        (
            SUITE + "  - {name: d, kind: demos, agent: {name: astar}, episodes: 2}\n"
            "  - {name: p, kind: train, agent: {name: hrl}, total_steps: 8, demos_from: d}\n",
            ConfigError,
            "agent 'hrl' learns online and cannot start from demonstrations; agents that can: ppo-gnn, sota-drl",
        ),
        (
            SUITE + "  - {name: d, kind: demos, agent: {name: astar}, episodes: 2}\n"
            "  - {name: p, kind: train, agent: {name: ppo-gnn}, total_steps: 8, demos_from: d, demos_dir: x}\n",
            ConfigError,
            "give at most one of 'demos_from'",
        ),
        (
            SUITE
            + "  - {name: p, kind: train, agent: {name: ppo-gnn, params: {demo_loss_coef: 0.5}}, total_steps: 8}\n",
            ConfigError,
            "demo_loss_coef 0.5 needs demonstrations: name 'demos_from'",
        ),
        (
            SUITE + "  - {name: h, kind: train, agent: {name: hrl, params: {demo_loss_coef: 0.5}}, total_steps: 8}\n",
            ConfigError,
            "demo_loss_coef must be 0: hrl does not learn from demonstrations",
        ),
    ],
)
def test_bad_suites_are_rejected_with_one_clear_message(tmp_path, text, error, match):
    with pytest.raises(error, match=match) as err:
        load_suite(write(tmp_path, text))
    assert "\n" not in str(err.value)


def test_a_bc_train_job_depends_on_its_demos_job(tmp_path):
    text = SUITE + (
        "  - {name: d, kind: demos, agent: {name: astar}, episodes: 3, seed: 5}\n"
        "  - {name: b, kind: train, agent: {name: bc, params: {max_epochs: 2}}, demos_from: d}\n"
        "  - {name: e, kind: evaluate, policy_from: b, episodes: 2}\n"
    )
    jobs = {j.name: j for j in load_suite(write(tmp_path, text)).jobs}
    assert (jobs["d"].episodes, jobs["d"].seed, jobs["d"].agent.name) == (3, 5, "astar")
    assert jobs["b"].depends_on == jobs["d"].job_id and jobs["b"].demos_from == "d"
    assert jobs["e"].depends_on == jobs["b"].job_id and jobs["e"].agent.name == "bc"


def test_a_ppo_gnn_train_job_that_names_demos_warm_starts_from_them_and_depends_on_them(tmp_path):
    text = SUITE + (
        "  - {name: d, kind: demos, agent: {name: astar}, episodes: 3}\n"
        "  - {name: p, kind: train, agent: {name: ppo-gnn}, total_steps: 8, demos_from: d}\n"
    )
    jobs = {j.name: j for j in load_suite(write(tmp_path, text)).jobs}
    assert jobs["p"].depends_on == jobs["d"].job_id and jobs["p"].total_steps == 8
    assert jobs["p"].job_id != jobs["train"].job_id


def test_unknown_suite_name_lists_the_shipped_ones():
    with pytest.raises(UnknownNameError, match="known suites: baselines, paper, paper-lite, quick, smoke"):
        load_suite("quik")


def test_train_jobs_may_take_their_own_seed_and_evaluations_keep_the_suites(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(
        "name: seeds\nseed: 3\njobs:\n"
        "  - {name: a, kind: train, agent: {name: ppo-gnn}, total_steps: 256, seed: 11}\n"
        "  - {name: b, kind: train, agent: {name: ppo-gnn}, total_steps: 256}\n"
        "  - {name: e, kind: evaluate, policy_from: a, episodes: 2}\n"
    )
    jobs = {j.name: j for j in load_suite(str(path)).jobs}
    assert (jobs["a"].seed, jobs["b"].seed, jobs["e"].seed) == (11, 3, 3)
    assert jobs["a"].job_id != jobs["b"].job_id
    path.write_text(path.read_text().replace("episodes: 2}", "episodes: 2, seed: 5}"))
    with pytest.raises(ConfigError, match="seed is for train jobs"):
        load_suite(str(path))
    path.write_text("name: seeds\nseed: -1\njobs:\n  - {name: e, kind: evaluate, agent: {name: astar}, episodes: 2}\n")
    with pytest.raises(ConfigError, match="seed must be a non-negative integer, got -1"):
        load_suite(str(path))


def test_exponent_floats_are_numbers_as_in_yaml_1_2(tmp_path):
    text = SUITE.replace("{name: ppo-gnn}", "{name: ppo-gnn, params: {learning_rate: 3e-4}}")
    assert load_suite(write(tmp_path, text)).jobs[0].agent.params["learning_rate"] == 3e-4


def test_the_shipped_suites_keep_the_job_ids_their_stores_hold():
    """A rerun finds its finished jobs by these ids, and the runs hold these params: computed before JobSpec held
    typed agent, scenario and validation specs, they stayed. What changes them is a change of what the jobs compute:
    the suite files, or a scenario default (2026-12-21: the reward's ``yield_violation`` cost, which every resolved
    scenario carries; the ids before it were 33c39b3833f1 and b505b5042a23). The vector core as the default changed
    what the jobs log (``simulation_core: vector``), not their ids: it computes fast's episodes bit for bit. smoke's
    episodes were cut from 20 s to 10 s the same day (its ids before: 4de293c52e7e, 9f102b40c9af, a37cfed6b8b1)."""
    smoke, quick = load_suite("smoke"), load_suite("quick")
    jobs = {j.name: j for j in smoke.jobs}
    assert (smoke.suite_id, quick.suite_id) == ("28b1d5d2eddc", "27d7342b7cbd")  # every job's id
    assert (jobs["train-ppo-gnn"].job_id, quick.jobs[0].job_id) == ("486541c87a71", "e88f033ca01c")
    assert jobs["ablation/no-gnn/train"].job_id == "5a19c0a6744a"
    # what a job logs (its params and config.json): the smoke train job's validation towns included
    assert stable_id(to_dict(jobs["train-ppo-gnn"])) == "bf2925ab36f1"
    assert stable_id(to_dict(quick.jobs[0])) == "c26e4b93c65d"  # cd877b8450e9 on the fast core
