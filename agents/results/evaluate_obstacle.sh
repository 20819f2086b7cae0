#!/usr/bin/env bash
# The KukaObstacle-v1 results table: every fixed strict hierarchy, avoidance deleted, three
# constant non-strict priorities (alpha_12 in {0.2, 0.5, 0.8}, tasks 1 and 2 above posture), the
# env's scripted rule, random, CMA-ES (its best profile) and the three PPO seeds (their final
# models), over 10 episodes on seeds 1000-1009, which no training or model selection used.
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
policies=()
for order in "1>2>3" "1>3>2" "2>1>3" "2>3>1" "3>1>2" "3>2>1" "2>3"; do policies+=(--policy "fixed:$order"); done
for a12 in 0.2 0.5 0.8; do policies+=(--policy "alpha:$a12,0.0,0.0"); done
policies+=(--policy scripted --policy random --policy "cmaes:agents/logs/cmaes/KukaObstacle-v1_0")
policies+=(--policy "sb3:agents/logs/ppo/KukaObstacle-v1_*")
ghc-gym evaluate --env ghc_gym/KukaObstacle-v1 --episodes 10 --seed 1000 \
  --out agents/results/KukaObstacle-v1 "${policies[@]}"
