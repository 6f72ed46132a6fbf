import os

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")


# The longest file (about 4 minutes, the smoke suite end to end) goes first of all, so no worker ends alone on it.
LONGEST = "tests/test_end_to_end.py"


def pytest_collection_modifyitems(items):
    """The slow (end-to-end) tests first, the longest file before them: with ``-n 2 --dist loadfile`` (pytest-xdist,
    scripts/test.sh) the long ones start at once and the short ones fill the gaps around them, instead of one long
    test running alone at the end."""
    items.sort(key=lambda item: (not item.nodeid.startswith(LONGEST), item.get_closest_marker("slow") is None))
