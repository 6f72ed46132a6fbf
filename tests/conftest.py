import os
import tempfile

import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
# Stable-Baselines3 makes a new empty tempdir/SB3-<date and time> folder for every learn() without a log folder of
# its own (thirty-odd per test run): one shared folder instead.
os.environ.setdefault("SB3_LOGDIR", os.path.join(tempfile.gettempdir(), "urbanexp-sb3-logs"))


# The longest file (about 4 minutes, the smoke suite end to end) goes first of all, so no worker ends alone on it.
LONGEST = "tests/test_end_to_end.py"


def pytest_collection_modifyitems(items):
    """The slow (end-to-end) tests first, the longest file before them: with ``-n 2 --dist loadfile`` (pytest-xdist,
    scripts/test.sh) the long ones start at once and the short ones fill the gaps around them, instead of one long
    test running alone at the end."""
    items.sort(key=lambda item: (not item.nodeid.startswith(LONGEST), item.get_closest_marker("slow") is None))


@pytest.fixture(scope="session")
def write_demos():
    """``write(envs, folder, seeds)``: A*'s episodes of ``seeds`` on ``envs`` recorded into a demonstration folder,
    in seed order."""
    from urbanexp.agents import AgentSpec, build_agent
    from urbanexp.pipelines.rollout import RolloutLoop, record_episodes
    from urbanexp.platform.demos import DemoEpisode, DemoWriter

    def write(envs, folder, seeds):
        expert = build_agent(AgentSpec("astar"), envs[0].observation_space, envs[0].action_space)
        writer = DemoWriter(folder, envs[0].observation_space, envs[0].action_space, {"agent": {"name": "astar"}})
        for t in sorted(record_episodes(RolloutLoop(envs, expert, iter(seeds))), key=lambda t: t.episode.seed):
            e = t.episode
            writer.append(
                DemoEpisode(
                    e.seed, t.observations, t.actions, t.rewards, t.terminated, t.truncated,
                    e.termination, e.episode_return, e.metrics, e.context,
                )
            )  # fmt: skip

    return write
