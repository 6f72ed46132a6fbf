"""run-suite's progress: a first line for the whole suite (jobs done, running, waiting, the plan's estimate) beside
one line per running job."""

import io

from rich.console import Console
from rich.progress import Progress

from urbanexp.cli_common import RichProgress
from urbanexp.suites.kinds import runs_alone
from urbanexp.suites.plan import progress_units
from urbanexp.suites.suite import load_suite


def test_the_suite_line_counts_jobs_done_running_and_waiting():
    bars = Progress(console=Console(file=io.StringIO()))
    shown = RichProgress(bars, {"train", "demos", "main"}, "0:10:00 here")
    suite = bars.tasks[0]
    assert suite.description == "suite: 0 running, 3 waiting" and suite.fields["rate"] == "plan ~0:10:00 here"
    shown.job_finished("demos", "finished in an earlier run: skipped")  # a resumed suite's skipped job
    shown.job_started("train", 100, "steps")
    shown.job_started("train (warm start)", 10, "passes")  # a job's own phase: not a job of the suite
    assert (suite.description, suite.completed) == ("suite: 1 running, 1 waiting", 1)
    shown.job_finished("train (warm start)", "cloned")
    shown.job_finished("train", "100 steps")
    shown.job_started("main", 40, "episodes")
    shown.job_finished("main", "success 0.5")
    assert (suite.description, suite.completed, suite.total) == ("suite: 0 running, 0 waiting", 3, 3)


def test_the_units_are_what_run_suite_reports_jobs_under():
    suite = load_suite("quick")
    units = progress_units(list(suite.jobs))
    alone = {j.name for j in suite.jobs if runs_alone(j)}
    assert alone <= units and "weather-noise" in units and "main" in units
    assert not any(j.name in units for j in suite.jobs if not runs_alone(j) and j.name != j.group)  # grid cells
