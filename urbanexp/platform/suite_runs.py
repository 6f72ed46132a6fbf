"""A suite's run in a tracking store, found by name or run id: what pipelines (replays) and reports both read,
below both of them. ``REPLAYS`` names the suite run's artifact folder of replays (pipelines/replay.py writes it,
reports/build.py draws it)."""

from __future__ import annotations

import re

from urbanexp.platform.errors import UrbanexpError
from urbanexp.platform.tracking import EXPERIMENT, TAG_KIND, TAG_SUITE, filter_literal, find_run, guarded_client

RUN_ID = re.compile(r"^[0-9a-f]{32}$")
REPLAYS = "replays"  # artifact folder of the suite run that pipelines/replay.py writes


def client_for(tracking_uri: str):
    from mlflow.tracking import MlflowClient

    return guarded_client(MlflowClient(tracking_uri=tracking_uri), tracking_uri)


def resolve_suite_run(client, suite: str):
    """The suite run with this run id, or the latest suite run of this name (a 32-hex name that is no run id
    is looked up as a name)."""
    experiment = client.get_experiment_by_name(EXPERIMENT)
    if experiment is None:
        raise UrbanexpError(
            f"no urbanexp runs in the tracking store at {client.tracking_uri}; "
            "run `urbanexp run-suite` first or pass --tracking-uri"
        )
    run = find_run(client, suite) if RUN_ID.match(suite) else None
    if run is not None:
        if run.data.tags.get(TAG_KIND) != "suite":
            raise UrbanexpError(f"run {suite} is not a suite run; give a suite name or a suite run id")
        return run
    runs = client.search_runs(
        [experiment.experiment_id],
        f"tags.`{TAG_SUITE}` = {filter_literal(suite, 'suite name')} and tags.`{TAG_KIND}` = 'suite'",
        order_by=["attributes.start_time DESC"],
        max_results=1,
    )
    if not runs:
        names = sorted(
            {
                r.data.tags.get(TAG_SUITE, "")
                for r in client.search_runs([experiment.experiment_id], f"tags.`{TAG_KIND}` = 'suite'", max_results=500)
            }
            - {""}
        )
        given = f"no suite run named '{suite}'"
        if RUN_ID.match(suite):
            given = f"no run with id {suite} and no suite run of that name"
        raise UrbanexpError(f"{given} in {client.tracking_uri}; suites with runs: {', '.join(names) or '(none)'}")
    return runs[0]
