"""``urbanexp demos``: record an expert's seeded episodes as a Minari dataset, and show one."""

from __future__ import annotations

from typing import Annotated

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from urbanexp.cli_common import RichProgress, console, fail
from urbanexp.platform.errors import UrbanexpError

demos_app = typer.Typer(
    no_args_is_help=True, rich_markup_mode=None, help="Record an expert's episodes as demonstrations, and show them."
)


@demos_app.command("collect")
def demos_collect(
    out: Annotated[str, typer.Option(help="The dataset folder (a Minari dataset); rerun on it to resume.")],
    agent: Annotated[str, typer.Option(help="The expert: a registered agent name.")] = "astar",
    episodes: Annotated[int, typer.Option(help="Seeded episodes in all (those already in --out are skipped).")] = 20,
    scenario: Annotated[str, typer.Option(help="A registered scenario name.")] = "town-grid",
    scenario_params: Annotated[
        str, typer.Option(help="Scenario overrides as a YAML mapping, e.g. '{traffic_density: 1.5}'.")
    ] = "{}",
    seed: Annotated[int, typer.Option(help="Base seed of the episode seeds.")] = 0,
    workers: Annotated[int, typer.Option(help="Ray rollout actors.")] = 2,
    envs_per_worker: Annotated[int, typer.Option(help="Envs per actor.")] = 1,
    address: Annotated[str | None, typer.Option(help="Join this Ray cluster instead of starting a local Ray.")] = None,
) -> None:
    """Record seeded expert episodes (every observation modality, action, reward, termination, context)."""
    import yaml

    from urbanexp.pipelines.demos import collect_demos, demos_job, format_summary
    from urbanexp.platform.errors import ConfigError
    from urbanexp.platform.execution import ray_session

    try:
        params = yaml.safe_load(scenario_params)
        if not isinstance(params, dict):
            raise ConfigError(f"--scenario-params must be a YAML mapping, got {scenario_params!r}")
        job = demos_job(agent, episodes, scenario, params, seed, workers, envs_per_worker)
        columns = [
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[rate]}"),
        ]
        with Progress(*columns, TimeElapsedColumn(), console=console) as bars, ray_session(address, workers):
            summary = collect_demos(job, out, RichProgress(bars))
    except UrbanexpError as error:
        raise fail(error) from None
    for line in format_summary(summary):
        typer.echo(line)


@demos_app.command("show")
def demos_show(folder: Annotated[str, typer.Argument(help="A folder written by `urbanexp demos collect`.")]) -> None:
    """Counts and outcome shares of a demonstration dataset."""
    from urbanexp.pipelines.demos import format_summary, summarize

    try:
        lines = format_summary(summarize(folder))
    except UrbanexpError as error:
        raise fail(error) from None
    for line in lines:
        typer.echo(line)
