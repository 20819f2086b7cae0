#!/usr/bin/env bash
# The action-space pilot on KukaObstacle-v2: PPO in each direct action layer (the shipped ppo.yml
# entry of the id, the registered 10 Hz decision rate), then every layer's policy, the tuned rule
# and the three best fixed orders under the study's conditions (agents/action_spaces.py).
# Usage: agents/scripts/action_spaces.sh [train|evaluate]
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
env_id=ghc_gym/KukaObstacle-v2
logs=agents/logs/action_spaces
if [ "${1:-evaluate}" = train ]; then
  for layer in torque joint_target task_target; do
    ghc-gym train --algo ppo --env "$env_id" --seed 0 --log-folder "$logs/$layer" \
      --env-kwargs "{action: $layer}" --eval-freq 25000 --eval-episodes 5 --no-progress
  done
  exit 0
fi
python agents/action_spaces.py --env "$env_id" --out agents/results/action_spaces/KukaObstacle-v2 \
  --episodes 10 --seed 1000 \
  --condition nominal --condition mass_mismatch=0.1 --condition mass_mismatch=0.3 \
  --condition q_noise=0.001,v_noise=0.01 --condition delay=0.005 \
  --policy "sb3:agents/results/v2/runs/ppo/ghc_gym-KukaObstacle-v2_3" \
  --policy "sb3:$logs/torque/ppo/ghc_gym-KukaObstacle-v2_1" \
  --policy "sb3:$logs/joint_target/ppo/ghc_gym-KukaObstacle-v2_1" \
  --policy "sb3:$logs/task_target/ppo/ghc_gym-KukaObstacle-v2_1" \
  --policy "scripted:near=0.2" --policy "fixed:2>1>3" --policy "fixed:2>3>1" --policy "fixed:1>2>3"
