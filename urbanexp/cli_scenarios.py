"""``urbanexp scenarios``: list, show and draw the registered scenarios; import nuScenes statistics."""

from __future__ import annotations

from typing import Annotated

import typer
from rich.console import Console

from urbanexp.cli_common import console, fail
from urbanexp.platform.errors import UrbanexpError

scenarios_app = typer.Typer(
    no_args_is_help=True, rich_markup_mode=None, help="List, inspect and draw the registered scenarios."
)


@scenarios_app.command("list")
def scenarios_list() -> None:
    """Every registered scenario: name, family and main parameters."""
    from rich.table import Table

    from urbanexp.pipelines.scenario_views import scenario_rows

    table = Table("name", "family", "parameters")
    for row in scenario_rows():
        table.add_row(row["name"], row["family"], row["parameters"])
    Console().print(table)


@scenarios_app.command("show")
def scenarios_show(name: Annotated[str, typer.Argument(help="A registered scenario name.")]) -> None:
    """The scenario's full resolved config, as YAML (every key can be overridden in a suite's params)."""
    import yaml

    from urbanexp.pipelines.scenario_views import scenario_config

    try:
        typer.echo(yaml.safe_dump(scenario_config(name), sort_keys=False))
    except UrbanexpError as error:
        raise fail(error) from None


@scenarios_app.command("render")
def scenarios_render(
    name: Annotated[str, typer.Argument(help="A registered scenario name.")],
    out: Annotated[
        str, typer.Option(help="Output file: .png for the town, .gif for an episode (with --agent).")
    ] = "town.png",
    seed: Annotated[int, typer.Option(help="Episode seed: town traffic, route and obstacles.")] = 0,
    agent: Annotated[str | None, typer.Option(help="Drive an episode with this agent and write a GIF.")] = None,
    steps: Annotated[int, typer.Option(help="At most this many policy steps in the GIF.")] = 300,
) -> None:
    """Draw the scenario top-down (town, route, traffic, obstacles), or an episode of an agent as a GIF."""
    from urbanexp.pipelines.scenario_views import render

    try:
        path = render(name, seed, out, agent, steps)
    except UrbanexpError as error:
        raise fail(error) from None
    console.print(f"wrote {path}")


@scenarios_app.command("import-nuscenes")
def scenarios_import_nuscenes(
    dataroot: Annotated[str, typer.Argument(help="The nuScenes dataroot: the folder that holds VERSION/.")],
    out: Annotated[str, typer.Option(help="Scenario-statistics JSON to write.")] = "nuscenes-stats.json",
    version: Annotated[str, typer.Option(help="The table folder under the dataroot.")] = "v1.0-mini",
) -> None:
    """Agent counts (moving and parked vehicles apart), speeds, hard braking and night/rain shares from a
    nuScenes-format dataroot, for randomize.statistics."""
    from urbanexp.envs.tools.nuscenes_stats import write_statistics

    try:
        path = write_statistics(dataroot, out, version)
    except UrbanexpError as error:
        raise fail(error) from None
    console.print(f"wrote {path}")
