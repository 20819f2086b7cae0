#!/usr/bin/env bash
# The KukaLemniscate-v1 and KukaForce-v1 tables (registered defaults): every fixed strict
# hierarchy, the env's scripted rule, random and the one PPO run (final model), over 10 episodes
# on seeds 1000-1009, which no training or model selection used.
# Usage: evaluate_other.sh lemniscate|force
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
case "$1" in
  lemniscate) env=KukaLemniscate-v1 ;;
  force) env=KukaForce-v1 ;;
  *) echo "usage: $0 lemniscate|force" >&2; exit 2 ;;
esac
policies=()
for order in "1>2>3" "1>3>2" "2>1>3" "2>3>1" "3>1>2" "3>2>1"; do policies+=(--policy "fixed:$order"); done
policies+=(--policy scripted --policy random --policy "sb3:agents/logs/ppo/${env}_*")
ghc-gym evaluate --env "ghc_gym/$env" --episodes 10 --seed 1000 --out "agents/results/$env" "${policies[@]}"
