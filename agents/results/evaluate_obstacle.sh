#!/usr/bin/env bash
# The KukaObstacle-v1 results table: every fixed strict hierarchy, avoidance deleted, the best
# constant non-strict priority of search_alpha.sh, the env's scripted rule, random, CMA-ES (its best
# profile), the three PPO seeds and the three SAC seeds (final models), over 10 episodes on seeds
# 1000-1009, which no training or model selection used. `evaluate_obstacle.sh real` evaluates the
# `real`-preset PPO run against the fixed orders, the scripted rule and random under that preset.
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
policies=()
for order in "1>2>3" "1>3>2" "2>1>3" "2>3>1" "3>1>2" "3>2>1" "2>3"; do policies+=(--policy "fixed:$order"); done
if [ "${1:-paper}" = real ]; then
  policies+=(--policy scripted --policy random --policy "sb3:agents/logs/real/ppo/KukaObstacle-v1_*")
  ghc-gym evaluate --env ghc_gym/KukaObstacle-v1 --env-kwargs "{preset: real}" --episodes 10 --seed 1000 \
    --out agents/results/KukaObstacle-v1-real "${policies[@]}"
  exit 0
fi
best=$(python -c "import json,sys; print(json.load(open(sys.argv[1]))['ranked'][0]['policy'])" \
  agents/results/KukaObstacle-v1/alpha_search/best.json)
policies+=(--policy "$best" --policy "alpha:0.2,0,0" --policy scripted --policy random)
policies+=(--policy "cmaes:agents/logs/cmaes/KukaObstacle-v1_0")
policies+=(--policy "sb3:agents/logs/ppo/KukaObstacle-v1_*" --policy "sb3:agents/logs/sac/KukaObstacle-v1_*")
ghc-gym evaluate --env ghc_gym/KukaObstacle-v1 --episodes 10 --seed 1000 \
  --out agents/results/KukaObstacle-v1 "${policies[@]}"
