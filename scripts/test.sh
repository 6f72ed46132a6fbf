#!/usr/bin/env bash
# The test command: set up .venv if needed, then run the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export SDL_VIDEODRIVER=offscreen
exec .venv/bin/python -m pytest -q "$@"
