#!/usr/bin/env bash
# The test command: set up .venv if needed, then run the whole test suite, two test files at a time
# (pytest-xdist: the end-to-end tests wait on process starts and single-threaded report building often enough
# that a second file fills the idle core; measured on 2 cores, 1,063-1,113 s one at a time, 958 s two at a time).
# --no-loadscope-reorder keeps tests/conftest.py's order (the longest file first): pytest-xdist 3.9 otherwise
# sends the files with the most tests first, and the one-test end-to-end file started last, 10 minutes in.
# --durations=25 ends the log with the 25 slowest tests, to see where CI's minutes go.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export SDL_VIDEODRIVER=offscreen
exec .venv/bin/python -m pytest -q -n 2 --dist loadfile --no-loadscope-reorder --durations=25 "$@"
