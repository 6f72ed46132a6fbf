#!/usr/bin/env bash
# Create .venv and install urbanexp with its test extras; torch first, at its pinned version.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3.11}
command -v "$PYTHON" >/dev/null || PYTHON=python3
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
# torch first, from the pinned constraint, so nothing later can pull a multi-GB CUDA build.
# TORCH_INDEX_URL (e.g. https://download.pytorch.org/whl/cpu) names the index torch alone comes from, for a machine
# where the default index would give a CUDA build; unset, the default index (here the local wheels) serves it.
.venv/bin/python -m pip install --quiet -c constraints.txt ${TORCH_INDEX_URL:+--index-url "$TORCH_INDEX_URL"} torch
.venv/bin/python -m pip install --quiet -c constraints.txt -e ".[dev]"
