#!/usr/bin/env bash
# Build the documentation (HTML) and run the page doctests; warnings are errors.
set -euo pipefail
cd "$(dirname "$0")/.."
export EVRCTL_FAST=1 MPLBACKEND=Agg MUJOCO_GL="${MUJOCO_GL:-egl}" PYOPENGL_PLATFORM="${PYOPENGL_PLATFORM:-egl}"
start=$(date +%s)
rm -rf docs/_build docs/auto_examples docs/api/generated docs/sg_execution_times.rst  # generated; always fresh
python -m sphinx -E -W --keep-going -q -b html docs docs/_build/html
python -m sphinx -W --keep-going -q -b doctest -D plot_gallery=0 docs docs/_build/doctest
echo "docs: built and doctested in $(( $(date +%s) - start )) s"
