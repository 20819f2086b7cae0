#!/usr/bin/env bash
# PPO on KukaPrioritySwitch-v1, 300k env steps per seed, with the set-up of agents/hyperparams/ppo.yml:
# a discrete choice among 8 hierarchies (HierarchyActions) at 10 Hz on 250 Hz control, 500-step episodes.
# Usage: run_ppo_switch.sh [paper|random] SEED...   (the phase order: the paper's, or random per episode)
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
phases="${1:-paper}"; shift || true
if [ "$phases" = random ]; then kwargs="{phase_hierarchies: random}"; log=agents/logs/random_phases
else kwargs="{}"; log=agents/logs; fi
for seed in "${@:-0}"; do
  ghc-gym train --algo ppo --env ghc_gym/KukaPrioritySwitch-v1 --env-kwargs "$kwargs" --seed "$seed" \
    --total-timesteps 300000 --eval-freq 50000 --eval-episodes 3 --log-folder "$log" --no-progress
done
