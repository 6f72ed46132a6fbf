from PIL import Image
from typer.testing import CliRunner

from urbanexp.cli import app

runner = CliRunner()


def test_scenarios_list_and_show():
    listed = runner.invoke(app, ["scenarios", "list"])
    assert listed.exit_code == 0 and "town-grid" in listed.output and "straight-road" in listed.output
    shown = runner.invoke(app, ["scenarios", "show", "town-grid"])
    assert shown.exit_code == 0 and "traffic_density: 2.0" in shown.output and "weather:" in shown.output
    bad = runner.invoke(app, ["scenarios", "show", "town-gird"])
    assert bad.exit_code == 2 and "Did you mean 'town-grid'" in bad.output


def test_render_a_town_and_an_episode(tmp_path):
    png, gif = tmp_path / "town.png", tmp_path / "episode.gif"
    result = runner.invoke(app, ["scenarios", "render", "town-grid", "--seed", "3", "--out", str(png)])
    assert result.exit_code == 0, result.output
    assert Image.open(png).size[0] > 300
    result = runner.invoke(
        app, ["scenarios", "render", "straight-road", "--agent", "astar", "--steps", "8", "--out", str(gif)]
    )
    assert result.exit_code == 0, result.output
    assert Image.open(gif).n_frames == 9  # the reset frame and 8 steps


def test_render_rejects_bad_outputs(tmp_path):
    result = runner.invoke(app, ["scenarios", "render", "town-grid", "--out", str(tmp_path / "town.jpg")])
    assert result.exit_code == 2 and ".png" in result.output
    result = runner.invoke(
        app, ["scenarios", "render", "town-grid", "--agent", "astar", "--out", str(tmp_path / "e.png")]
    )
    assert result.exit_code == 2 and ".gif" in result.output
    assert list(tmp_path.iterdir()) == []
