from urbanexp.suites.kinds import JOB_KINDS, runs_alone
from urbanexp.suites.suite import load_suite


def test_the_jobs_that_learn_or_collect_run_alone_and_evaluations_as_episode_tasks():
    assert {k for k, kind in JOB_KINDS.items() if kind.runs_alone} == {"train", "demos", "adapt"}


def test_every_resolved_job_of_a_shipped_suite_has_a_kind_that_says_how_it_runs():
    jobs = load_suite("baselines").jobs
    assert {j.kind for j in jobs} == {"train", "demos", "evaluate", "adapt"}
    assert all(runs_alone(j) == (j.kind != "evaluate") for j in jobs)
