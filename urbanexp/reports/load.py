"""Reading suite runs and their episode records back from MLflow."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pandas as pd

from urbanexp.platform.errors import UrbanexpError
from urbanexp.platform.fingerprint import TAG_COMPUTE, TAG_FINGERPRINT, TAG_PACKAGES, TAG_SENSORS
from urbanexp.platform.records import EPISODES_ARTIFACT, read_records
from urbanexp.platform.tracking import (
    TAG_JOB,
    TAG_KIND,
    child_runs,
    download_artifact,
)
from urbanexp.reports.derived import DEFAULT_STAGE
from urbanexp.reports.fig6 import CURVE_METRICS

NO_RECORDS = ("train", "demos")  # job kinds whose runs hold no evaluation records
UNRECORDED = "(not recorded)"  # the fingerprint of runs made before fingerprints were logged


def load_episodes(client, suite_run) -> pd.DataFrame:
    """Every EpisodeRecord of the suite's finished runs that wrote episodes (evaluation, grid, transfer,
    ablation and adaptation jobs), in one frame, with three columns from the run added: ``run_id`` (the MLflow
    run of the row), ``group`` (the suite file's job it was expanded from, e.g. one grid) and
    ``condition_cell`` (the condition a condition grid's cell set; "" where the job set none)."""
    frames = []
    with tempfile.TemporaryDirectory() as tmp:
        for run in child_runs(client, suite_run.info.experiment_id, suite_run.info.run_id):
            if run.data.tags.get(TAG_KIND) in NO_RECORDS or run.info.status != "FINISHED":
                continue
            if EPISODES_ARTIFACT not in {a.path for a in client.list_artifacts(run.info.run_id)}:
                continue
            path = download_artifact(client, run.info.run_id, EPISODES_ARTIFACT, Path(tmp) / run.info.run_id, run=run)
            params = run.data.params
            frames.append(
                read_records(path, run).assign(
                    run_id=run.info.run_id,
                    group=params.get("group") or run.data.tags.get(TAG_JOB, ""),
                    condition_cell=params.get("condition", ""),
                )
            )
    if not frames:
        raise UrbanexpError(f"suite run {suite_run.info.run_id} has no finished evaluation jobs to report on")
    frame = pd.concat(frames, ignore_index=True)
    if "stage" in frame.columns:  # rows of jobs from before the stages sit beside theirs: plain evaluations
        frame["stage"] = frame["stage"].fillna(DEFAULT_STAGE)
    return frame


def load_histories(client, suite_run, metrics=CURVE_METRICS) -> pd.DataFrame:
    """The training curves of the suite's training runs: one row per logged point, with the run's agent,
    ablation ``variant`` and ``train_seed`` from its params. An ablation's ``full`` variant may be its base
    train job itself (no variant logged; ablation evaluations name it as their policy): it is "full" too;
    a training job outside any ablation has variant ""."""
    rows = []
    runs = child_runs(client, suite_run.info.experiment_id, suite_run.info.run_id)
    full_bases = {
        r.data.params.get("policy_from")
        for r in runs
        if r.data.params.get("stage") == "ablation" and r.data.params.get("variant") == "full"
    }
    for run in runs:
        if run.data.tags.get(TAG_KIND) != "train":
            continue
        params = run.data.params
        job = run.data.tags.get(TAG_JOB, "")
        context = {
            "run_id": run.info.run_id,
            "job": job,
            "agent": params.get("agent.name", ""),
            "variant": params.get("variant") or ("full" if job in full_bases else ""),
            "train_seed": int(params.get("seed", -1)),
        }
        for metric in metrics:
            if metric in run.data.metrics:
                rows += [
                    {**context, "step": m.step, "metric": metric, "value": m.value}
                    for m in client.get_metric_history(run.info.run_id, metric)
                ]
    return pd.DataFrame(rows, columns=["run_id", "job", "agent", "variant", "train_seed", "step", "metric", "value"])


def load_fingerprints(client, suite_run) -> pd.DataFrame:
    """The installation fingerprint of each finished job run of the suite (platform/fingerprint.py): one row per
    fingerprint with its parts and the jobs made under it, most runs first; runs from before fingerprints were
    recorded count under ``(not recorded)``."""
    rows: dict[str, dict] = {}
    for run in child_runs(client, suite_run.info.experiment_id, suite_run.info.run_id):
        if run.info.status != "FINISHED":
            continue
        tags = run.data.tags
        key = tags.get(TAG_FINGERPRINT, UNRECORDED)
        row = rows.setdefault(
            key,
            {
                "fingerprint": key,
                "runs": 0,
                "compute": tags.get(TAG_COMPUTE, ""),
                "sensors": tags.get(TAG_SENSORS, ""),
                "packages": tags.get(TAG_PACKAGES, ""),
                "jobs": [],
            },
        )
        row["runs"] += 1
        row["jobs"].append(tags.get(TAG_JOB, run.info.run_id))
    frame = pd.DataFrame(list(rows.values()), columns=["fingerprint", "runs", "compute", "sensors", "packages", "jobs"])
    return frame.sort_values("runs", ascending=False, kind="stable").reset_index(drop=True)


def fingerprint_warning(fingerprints: pd.DataFrame) -> str | None:
    """One line when the runs a report compares were made under more than one installation fingerprint."""
    if len(fingerprints) < 2:
        return None
    parts = ", ".join(f"{r.fingerprint} ({r.runs} runs, e.g. {r.jobs[0]})" for r in fingerprints.itertuples())
    return (
        f"warning: the runs of this report were made under {len(fingerprints)} installation fingerprints: {parts}; "
        "a seed's numbers differ between them (the report's header lists what differs)"
    )
