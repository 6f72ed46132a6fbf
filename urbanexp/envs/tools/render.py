"""Top-down pictures of a scenario: the town, the route, traffic and obstacles; episodes as GIFs."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from urbanexp.envs.episode.scene import Scene, box_corners  # noqa: E402
from urbanexp.envs.sensors.camera import PALETTE, WORLD_RESOLUTION, world_raster  # noqa: E402


def draw_scene(ax, scene: Scene, title: str = "") -> None:
    """Town raster, route (blue), goal (star), traffic (red), obstacles (orange), ego (green)."""
    raster = world_raster(scene.town.spec)
    rgb = PALETTE[raster.labels].transpose(1, 0, 2)  # rows along y, columns along x
    x0, y0 = raster.origin
    x1 = x0 + raster.labels.shape[0] * WORLD_RESOLUTION
    y1 = y0 + raster.labels.shape[1] * WORLD_RESOLUTION
    ax.imshow(rgb, extent=(x0, x1, y1, y0), interpolation="nearest")  # y grows downwards, as in highway-env
    route = scene.route
    ax.plot(route.points[:, 0], route.points[:, 1], color="#4670dc", lw=2)
    goal = route.goal
    ax.plot(goal[0], goal[1], marker="*", color="#ffd21f", markersize=14, markeredgecolor="k")
    v, o = scene.vehicles, scene.obstacles
    for corners in box_corners(v[:, 0], v[:, 1], v[:, 2], v[:, 6], scene.vehicle_widths):
        ax.add_patch(Polygon(corners, closed=True, color="#dc3232"))
    for corners in box_corners(o[:, 0], o[:, 1], o[:, 2], o[:, 3], o[:, 4]):
        ax.add_patch(Polygon(corners, closed=True, color="#f0a020"))
    ego = box_corners(
        *(np.array([a]) for a in (*scene.ego_position, scene.ego_heading, scene.ego_length, scene.ego_width))
    )[0]
    ax.add_patch(Polygon(ego, closed=True, color="#32dc32", ec="k"))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y1, y0)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title, fontsize=10)


def render_town(env, out: str | Path, title: str = "") -> Path:
    """A PNG of the env's current scene."""
    fig, ax = plt.subplots(figsize=(7, 7), dpi=110)
    draw_scene(ax, env.unwrapped.scene(), title)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return Path(out)


def frame(env, title: str) -> np.ndarray:
    fig, ax = plt.subplots(figsize=(5, 5), dpi=80)
    draw_scene(ax, env.unwrapped.scene(), title)
    fig.tight_layout()
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return image


def save_gif(frames: list[np.ndarray], out: str | Path, fps: int = 5) -> Path:
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    images[0].save(out, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return Path(out)
