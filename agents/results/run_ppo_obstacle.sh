#!/usr/bin/env bash
# PPO on KukaObstacle-v1, three seeds, 300k env steps each (agents/hyperparams/ppo.yml), then the
# evaluation against the fixed hierarchies, the scripted rule and random on held-out seeds.
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
for seed in 0 1 2; do
  ghc-gym train --algo ppo --env ghc_gym/KukaObstacle-v1 --seed "$seed" --total-timesteps 300000 \
    --eval-freq 50000 --eval-episodes 5 --log-folder agents/logs --no-progress
done
