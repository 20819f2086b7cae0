#!/usr/bin/env bash
# One PPO seed (300k env steps, agents/hyperparams/ppo.yml) on: KukaObstacle-v1 under the `real`
# preset (gravity, datasheet limits), KukaLemniscate-v1 and KukaForce-v1 (registered defaults).
# Usage: run_ppo_other.sh real|lemniscate|force
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
common=(--algo ppo --seed 0 --total-timesteps 300000 --eval-freq 50000 --eval-episodes 3 --no-progress)
case "$1" in
  real) ghc-gym train "${common[@]}" --env ghc_gym/KukaObstacle-v1 --env-kwargs "{preset: real}" \
          --log-folder agents/logs/real ;;
  lemniscate) ghc-gym train "${common[@]}" --env ghc_gym/KukaLemniscate-v1 --log-folder agents/logs ;;
  force) ghc-gym train "${common[@]}" --env ghc_gym/KukaForce-v1 --log-folder agents/logs ;;
  *) echo "usage: $0 real|lemniscate|force" >&2; exit 2 ;;
esac
