#!/usr/bin/env bash
# The action-space study's tuning: 12 Optuna trials x 100k env steps per action layer on
# KukaObstacle-v2's selection seeds (agents/tune_layer.py), two layers at a time. Resumes: run it
# again after an interruption and only the missing trials run.
# Usage: agents/scripts/tune_layers.sh [LAYER ...]   (default: all four, in two streams)
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}" OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
tune() { for layer in "$@"; do python agents/tune_layer.py --layer "$layer" --trials 12 --steps 100000; done; }
if [ "$#" -gt 0 ]; then tune "$@"; exit 0; fi
tune torque hierarchies &
tune joint_target task_target &
wait
