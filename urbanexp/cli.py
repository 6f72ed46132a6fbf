"""The ``urbanexp`` command: thin Typer commands over pipelines and reports.

Mistakes in what the user asked for (UrbanexpError) become one line on stderr and exit code 2; a store that is
down or damaged (StoreError) one line and exit code 1.
"""

from __future__ import annotations

import shlex
from typing import Annotated

import typer
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from urbanexp.cli_common import RichProgress, TrackingUri, console, fail
from urbanexp.cli_demos import demos_app
from urbanexp.cli_scenarios import scenarios_app
from urbanexp.platform.errors import UrbanexpError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    rich_markup_mode=None,
    help="Deep-RL urban driving experiments: run suites on Ray, track them in MLflow, build reports.",
)


def _stopped(resume: str, terminated: bool) -> typer.Exit:
    """The one-line resume hint (``resume``: the command that resumes); exit 143 after SIGTERM, 130 after Ctrl-C
    (128 + the signal's number)."""
    typer.echo(
        f"{'terminated' if terminated else 'interrupted'}: run `{resume}` again to resume "
        "(finished jobs are skipped, training goes on from its last checkpoint)",
        err=True,
    )
    return typer.Exit(143 if terminated else 130)


def _resume_command(suite: str, options: dict[str, object]) -> str:
    """``urbanexp run-suite`` with the suite and the options given that locate and shape the same run (the store,
    the cluster, the report), so that the hint resumes what was stopped; defaults are left out."""
    parts = ["urbanexp", "run-suite", suite]
    for flag, value in options.items():
        if value is True:
            parts.append(flag)
        elif value not in (None, False):
            parts += [flag, str(value)]
    return shlex.join(parts)


@app.command("run-suite")
def run_suite_command(
    suite: Annotated[
        str, typer.Argument(help="A shipped suite name (see `urbanexp suites`) or a suite YAML path.")
    ] = "quick",
    tracking_uri: TrackingUri = None,
    address: Annotated[
        str | None,
        typer.Option(help="Join this Ray cluster (e.g. auto, or host:port) instead of starting a local Ray."),
    ] = None,
    report_dir: Annotated[
        str, typer.Option(help="Where the report (index.html, report.pdf, figures/) is written.")
    ] = "report",
    replays: Annotated[
        bool, typer.Option(help="Replay one shared episode per agent for the trajectory overlay and GIFs.")
    ] = True,
    report: Annotated[
        bool,
        typer.Option(
            help="Build the report (and its replays) when the jobs are done; --no-report leaves it to "
            "`urbanexp report`, which builds the same report from MLflow later.",
        ),
    ] = True,
    fresh: Annotated[
        bool,
        typer.Option(
            "--fresh",
            help="Start a new suite run instead of resuming the last "
            "run of this suite (which skips its finished jobs).",
        ),
    ] = False,
    plan: Annotated[
        bool,
        typer.Option(
            "--plan",
            help="Print the job graph, the steps of each job (and its passes over demonstrations) and the estimated "
            "wall time; run and write nothing.",
        ),
    ] = False,
    cluster_cpus: Annotated[int, typer.Option(help="With --plan: the CPUs of the Ray cluster to estimate for.")] = 64,
    cluster_gpus: Annotated[
        int, typer.Option(min=0, help="With --plan: the GPUs of that cluster (for jobs whose learner asks for one).")
    ] = 0,
    max_concurrent: Annotated[
        int,
        typer.Option(
            min=0,
            help="Jobs that learn or collect (train, adapt, demos) at once; 0: as many as the Ray cluster holds "
            "(each in a placement group of its resources); 1: one at a time. Results do not depend on it.",
        ),
    ] = 0,
) -> None:
    """Train and evaluate the agents of a suite on Ray workers, log everything to MLflow, then build the report."""
    from urbanexp.suites.suite import load_suite

    resume = _resume_command(
        suite,
        {
            "--tracking-uri": tracking_uri,
            "--address": address,
            "--report-dir": report_dir if report and report_dir != "report" else None,
            "--no-report": not report,
            "--no-replays": report and not replays,
            "--max-concurrent": max_concurrent or None,
        },
    )

    if plan:
        from urbanexp.platform.execution import available_cpus
        from urbanexp.suites.plan import format_plan

        try:
            if cluster_cpus < 1:
                raise UrbanexpError(f"--cluster-cpus must be a positive integer, got {cluster_cpus}")
            typer.echo(format_plan(load_suite(suite), available_cpus(), cluster_cpus, cluster_gpus))
        except UrbanexpError as error:
            raise fail(error) from None
        return
    from urbanexp.pipelines.replay import replay_suite
    from urbanexp.pipelines.run_suite import run_suite
    from urbanexp.platform.execution import available_cpus, sigterm_as_interrupt
    from urbanexp.platform.preflight import check_output_dir, check_tracking_uri
    from urbanexp.platform.tracking import resolve_tracking_uri
    from urbanexp.suites.plan import clock, progress_units, run_estimate

    try:
        with sigterm_as_interrupt() as sigterm:  # a scheduler's SIGTERM takes Ctrl-C's way: runs KILLED, Ray stopped
            spec = load_suite(suite)  # validated completely before anything is written
            # the store and the report folder too: a bad one must not cost the whole suite's run
            tracking_uri = check_tracking_uri(resolve_tracking_uri(tracking_uri))
            if report:
                check_output_dir(report_dir, "--report-dir", tracking_uri)
            columns = [
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[unit]}"),
                TextColumn("{task.fields[rate]}"),
                TimeElapsedColumn(),
                TimeRemainingColumn(),  # each job's ETA at its rate so far
            ]
            planned = clock(run_estimate(list(spec.jobs), available_cpus()))
            with Progress(*columns, console=console) as bars:
                bars.console.print(f"suite {spec.name}: {len(spec.jobs)} jobs from {spec.source}")
                shown = RichProgress(bars, progress_units(list(spec.jobs)), f"{planned} here")
                result = run_suite(spec, tracking_uri, address, shown, fresh=fresh, max_concurrent=max_concurrent)
            page = None
            if report:
                from urbanexp.reports.build import build_report  # scipy, matplotlib, weasyprint: 1.4 s to import

                for line in replay_suite(result.run_id, result.tracking_uri) if replays else []:
                    console.print(line)
                page = build_report(result.run_id, result.tracking_uri, report_dir, warn=console.print)
    except UrbanexpError as error:
        raise fail(error) from None
    except Exception as exc:  # a user mistake found on a Ray worker arrives wrapped in a RayTaskError
        cause = getattr(exc, "cause", None)
        while getattr(cause, "cause", None) is not None:  # raised in a rollout worker of a job's actor: twice
            cause = cause.cause
        if isinstance(cause, UrbanexpError):
            raise fail(cause) from None
        if sigterm.received:  # SIGTERM sent to the whole process group: Ray's workers died first
            raise _stopped(resume, terminated=True) from None
        raise
    except KeyboardInterrupt:
        raise _stopped(resume, terminated=sigterm.received) from None
    console.print(f"suite run {result.run_id} in {result.tracking_uri}")
    later = (
        f"not built (--no-report); build it with `urbanexp report {result.run_id} --tracking-uri {result.tracking_uri}`"
    )
    where = later if page is None else f"{page} and {page.with_name('report.pdf')}"
    console.print(f"report: {where}  (MLflow UI: {_ui_hint(result.tracking_uri)})")


def _ui_hint(tracking_uri: str) -> str:
    """How to see the store in MLflow's UI: a tracking server serves it at its own URL; a database `urbanexp ui`."""
    if tracking_uri.startswith(("http://", "https://")):
        return f"open {tracking_uri}"
    return f"urbanexp ui --tracking-uri {tracking_uri}"


@app.command("report")
def report_command(
    suite: Annotated[str, typer.Argument(help="Suite run id, or suite name (its latest run).")],
    tracking_uri: TrackingUri = None,
    out: Annotated[str, typer.Option(help="Output folder for index.html, report.pdf and figures/.")] = "report",
    replays: Annotated[
        bool, typer.Option(help="Replay one shared episode per agent for the trajectory overlay and GIFs.")
    ] = True,
) -> None:
    """Build the report of a suite run (HTML, PDF, every figure's data as CSV) from MLflow, and log it there."""
    from urbanexp.pipelines.replay import replay_suite
    from urbanexp.platform.preflight import check_output_dir
    from urbanexp.reports.build import build_report

    try:
        uri = _existing_store(tracking_uri)
        check_output_dir(out, "--out", uri)
        for line in replay_suite(suite, uri) if replays else []:
            console.print(line)
        page = build_report(suite, uri, out, warn=console.print)
    except UrbanexpError as error:
        raise fail(error) from None
    console.print(f"report: {page} and {page.with_name('report.pdf')}")


@app.command("ui")
def ui_command(
    tracking_uri: TrackingUri = None,
    port: Annotated[int, typer.Option(help="Port on 127.0.0.1.")] = 5000,
) -> None:
    """Open the MLflow UI on the project's tracking store, bound to 127.0.0.1."""
    import os

    from urbanexp.platform.tracking import resolve_tracking_uri
    from urbanexp.reports.ui import ui_arguments

    try:
        uri = resolve_tracking_uri(tracking_uri)
        # a tracking server serves its own UI: say so, rather than probe it
        args = ui_arguments(uri if uri.startswith(("http://", "https://")) else _existing_store(uri, False), port)
    except UrbanexpError as error:
        raise fail(error) from None
    console.print(f"MLflow UI on http://127.0.0.1:{port} (Ctrl-C stops it)")
    os.execv(args[0], args)


def _existing_store(tracking_uri: str | None, writable: bool = True) -> str:
    """The resolved tracking URI, which must name a store that exists and answers (commands that read it; all but
    ``urbanexp ui`` also write to it: the report, an adaptation's runs, the lock files)."""
    from urbanexp.platform.preflight import check_tracking_uri
    from urbanexp.platform.tracking import resolve_tracking_uri

    return check_tracking_uri(resolve_tracking_uri(tracking_uri), must_exist=True, writable=writable)


@app.command("export-policy")
def export_policy_command(
    run_id: Annotated[str, typer.Argument(help="The MLflow run id of a finished training job.")],
    out: Annotated[str, typer.Option(help="Where the ONNX file is written.")] = "policy.onnx",
    tracking_uri: TrackingUri = None,
) -> None:
    """Export a trained policy's deterministic actor to ONNX, checked against torch to 1e-4."""
    try:
        from urbanexp.pipelines.export_policy import export_policy

        path, error = export_policy(run_id, out, _existing_store(tracking_uri))
    except UrbanexpError as error:
        raise fail(error) from None
    console.print(f"policy: {path} (max |onnx - torch| action difference {error:.1e} on recorded observations)")


@app.command("adapt")
def adapt_command(
    run_id: Annotated[str, typer.Argument(help="The MLflow run id of a finished ppo-gnn or sota-drl training job.")],
    scenario: Annotated[
        list[str], typer.Option("--scenario", help="A scenario to adapt to, e.g. a held-out town (repeat for several).")
    ],
    episodes: Annotated[int, typer.Option(help="Seeded episodes per town before and after fine-tuning.")] = 20,
    budget: Annotated[
        int, typer.Option(help="New-town env steps per town, in whole rounds (the last may overshoot by one).")
    ] = 20_000,
    threshold: Annotated[float, typer.Option(help="Window success share below which fine-tuning runs.")] = 0.7,
    window: Annotated[int, typer.Option(help="Episodes of the sliding success window.")] = 10,
    workers: Annotated[int, typer.Option(help="Ray rollout actors.")] = 2,
    envs_per_worker: Annotated[int, typer.Option(help="Envs per rollout actor.")] = 1,
    seed: Annotated[int, typer.Option(help="Seed of the episodes and the replay draws.")] = 0,
    tracking_uri: TrackingUri = None,
    address: Annotated[
        str | None,
        typer.Option(help="Join this Ray cluster (e.g. auto, or host:port) instead of starting a local Ray."),
    ] = None,
) -> None:
    """Take a trained policy to held-out towns: monitor its success, fine-tune from a prioritized replay
    buffer when it drops (Eq. 12), and log success before and after with 95% intervals."""
    from urbanexp.pipelines.adapt import adapt_run

    settings = {"budget": budget, "threshold": threshold, "window": window}
    try:
        with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), console=console) as bars:
            results = adapt_run(
                run_id,
                scenario,
                settings,
                episodes,
                workers,
                envs_per_worker,
                seed,
                _existing_store(tracking_uri),
                address,
                progress=RichProgress(bars),
            )
    except UrbanexpError as error:
        raise fail(error) from None
    for town, child, s in results:
        console.print(
            f"{town}: success {s['adapt/success_before']:.2f} [{s['adapt/success_before_low']:.2f}, "
            f"{s['adapt/success_before_high']:.2f}] -> {s['adapt/success_after']:.2f} "
            f"[{s['adapt/success_after_low']:.2f}, {s['adapt/success_after_high']:.2f}] after "
            f"{s['adapt/new_town_steps']:.0f} new-town steps (run {child})"
        )


@app.command("suites")
def suites_command() -> None:
    """List the shipped suites."""
    from urbanexp.suites.suite import load_suite, shipped_suites

    for name in shipped_suites():
        typer.echo(f"{name}: {load_suite(name).description}")


@app.command("agents")
def agents_command() -> None:
    """List the registered agents (built-in and from the urbanexp.agents entry points)."""
    from urbanexp.agents import AGENTS

    for name in AGENTS.names():
        cls = AGENTS.get(name)
        # Its own summary, not one inherited from the agent it builds on, else its docstring's first line.
        summary = cls.__dict__.get("summary") or ((cls.__doc__ or "").strip().splitlines() or ["(no summary)"])[0]
        how = "not trained" if not cls.trainable else "trained online"
        how = "trained on demonstrations" if cls.learns_from_demos else how
        how = "trained online, may warm-start from demonstrations" if cls.warm_starts_from_demos else how
        typer.echo(f"{name} ({how}): {summary}")


app.add_typer(demos_app, name="demos")
app.add_typer(scenarios_app, name="scenarios")


def main() -> None:
    app()


if __name__ == "__main__":
    main()
