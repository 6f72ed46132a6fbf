#!/usr/bin/env bash
# The main job: set up .venv if needed, then run a suite (default: quick) with the embedded defaults.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/urbanexp run-suite "$@"
