#!/usr/bin/env bash
# CMA-ES over RBF priority profiles on KukaObstacle-v1 (agents/hyperparams/cmaes.yml) with a
# reduced budget: 10 generations of 12 candidates x 3 episodes (360 episodes, 360k env steps).
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
ghc-gym train --algo cmaes --env ghc_gym/KukaObstacle-v1 --seed 0 --n-envs 1 \
  --hyperparams generations=10 --log-folder agents/logs --no-progress
