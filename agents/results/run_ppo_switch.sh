#!/usr/bin/env bash
# PPO on KukaPrioritySwitch-v1 (registered defaults), 300k env steps per seed (agents/hyperparams/ppo.yml).
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
for seed in "${@:-0}"; do
  ghc-gym train --algo ppo --env ghc_gym/KukaPrioritySwitch-v1 --seed "$seed" --total-timesteps 300000 \
    --eval-freq 50000 --eval-episodes 3 --log-folder agents/logs --no-progress
done
