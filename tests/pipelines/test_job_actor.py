from urbanexp.pipelines.job_actor import runner
from urbanexp.suites.kinds import JOB_KINDS


def test_every_kind_that_runs_alone_names_a_runner_that_imports():
    for name, kind in JOB_KINDS.items():
        if kind.runs_alone:
            assert callable(runner(name)), name
