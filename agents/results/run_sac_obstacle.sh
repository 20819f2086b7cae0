#!/usr/bin/env bash
# SAC on KukaObstacle-v1 (registered defaults, agents/hyperparams/sac.yml), 100k env steps per seed.
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
for seed in "${@:-0}"; do
  ghc-gym train --algo sac --env ghc_gym/KukaObstacle-v1 --seed "$seed" --total-timesteps 100000 \
    --eval-freq 25000 --eval-episodes 5 --log-folder agents/logs --no-progress
done
