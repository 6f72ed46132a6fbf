"""A grid interrupted part-way resumes with the cells that have not finished, and only those."""

import mlflow
import pandas as pd
import pytest

from urbanexp.pipelines.progress import SilentProgress
from urbanexp.pipelines.run_suite import run_suite
from urbanexp.suites.suite import load_suite

SUITE = """
name: grid-resume
workers: 1
scenario: {name: straight-road, params: {duration: 4.0}}
jobs:
  - {name: g, kind: evaluate, agent: {name: random}, episodes: 1, grid: {severity: 0..3}}
"""


class Counting(SilentProgress):
    """Counts the episodes each run starts; interrupts (as Ctrl-C would) when ``stop_at`` episodes are in."""

    def __init__(self, stop_at=None):
        self.stop_at, self.started = stop_at, 0

    def job_started(self, job, total, unit):
        self.started += total

    def job_advanced(self, job, done, rate):
        if self.stop_at is not None and done >= self.stop_at:
            raise KeyboardInterrupt


def finished_cells(uri):
    mlflow.set_tracking_uri(uri)
    runs = mlflow.search_runs(experiment_names=["urbanexp"])
    cells = runs[runs["tags.urbanexp.kind"] == "evaluate"]
    return cells[["tags.urbanexp.job", "run_id", "status"]]


@pytest.mark.slow
def test_an_interrupted_grid_resumes_with_its_unfinished_cells(tmp_path):
    path = tmp_path / "suite.yaml"
    path.write_text(SUITE)
    suite = load_suite(str(path))
    assert len(suite.jobs) == 4
    uri = f"sqlite:///{tmp_path / 'store.db'}"
    with pytest.raises(KeyboardInterrupt):
        run_suite(suite, uri, progress=Counting(stop_at=3))  # the third cell's episode is in, not yet written
    before = finished_cells(uri)
    assert len(before) == 2 and set(before["status"]) == {"FINISHED"}  # no half-written cell

    again = Counting()
    run_suite(suite, uri, progress=again)
    assert again.started == 2  # only the two cells left ran
    after = finished_cells(uri)
    assert sorted(after["tags.urbanexp.job"]) == [f"g/severity:{s}" for s in range(4)]
    assert set(after["status"]) == {"FINISHED"}
    kept = pd.merge(before, after, on="tags.urbanexp.job")
    assert (kept["run_id_x"] == kept["run_id_y"]).all()  # the finished cells were not run again
