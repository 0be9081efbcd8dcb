#!/usr/bin/env bash
# The training re-run, one command (docs/training-rerun.md):
#   train/rerun_all.sh [--target crawler|dual|swimmer ...] [--smoke] [--dry-run] [...]
# is `python -m magbots.training.rerun` run from the repository root with this checkout's
# code first on the path (see magbots/training/rerun.py for every option).
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL="${MUJOCO_GL:-egl}" OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"
exec python -m magbots.training.rerun "$@"
