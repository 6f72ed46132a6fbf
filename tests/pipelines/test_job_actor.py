from urbanexp.pipelines.job_actor import runner
from urbanexp.suites.kinds import JOB_KINDS


def test_every_kind_that_runs_alone_names_a_runner_that_imports():
    for name, kind in JOB_KINDS.items():
        if kind.runs_alone:
            assert callable(runner(name)), name


def test_scratch_folders_of_killed_job_actors_are_removed_and_live_ones_kept(tmp_path):
    """A job actor killed mid-job never runs its cleanup; the next one on the node removes what it left."""
    import os
    import subprocess

    from urbanexp.pipelines.job_actor import WORKDIR_PREFIX, remove_orphaned_workdirs

    gone = subprocess.Popen(["true"])
    gone.wait()
    dead = tmp_path / f"{WORKDIR_PREFIX}{gone.pid}-abc123"
    live = tmp_path / f"{WORKDIR_PREFIX}{os.getpid()}-def456"
    other = tmp_path / f"{WORKDIR_PREFIX}xyz789"  # not of the pid layout: never guessed at
    for folder in (dead, live, other):
        folder.mkdir()
        (folder / "checkpoint.pt").write_bytes(b"x")
    assert remove_orphaned_workdirs(tmp_path) == [dead]
    assert not dead.exists() and live.exists() and other.exists()
