#!/usr/bin/env bash
# CMA-ES over priority profiles on KukaPrioritySwitch-v1 (the paper's phase order, random targets),
# in the PPO runs' set-up: 20 generations x 12 candidates x 3 episodes (agents/hyperparams/cmaes.yml).
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
ghc-gym train --algo cmaes --env ghc_gym/KukaPrioritySwitch-v1 --seed 0 --n-envs 1 --log-folder agents/logs --no-progress
