#!/usr/bin/env bash
# Train one algorithm on one learning set-up, one run per seed, with the budgets and
# hyperparameters of the shipped files (ghc_gym/hyperparams/<algo>.yml); runs in the zoo's layout
# under agents/logs/v2/<algo>/.
# Usage: agents/scripts/train.sh ALGO ENV_ID SEED...   e.g. train.sh ppo ghc_gym/KukaObstacle-v2 0 1 2 3 4
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
algo="$1"; env_id="$2"; shift 2
ghc-gym train --algo "$algo" --env "$env_id" --seed "${@:-0}" --log-folder agents/logs/v2 \
  --eval-freq 25000 --eval-episodes 5 --no-progress
