#!/usr/bin/env bash
# Tune PPO's hyperparameters with the zoo's Optuna on one learning set-up: 20 trials of 50k env
# steps, TPE sampler, median pruner, 5 evaluation episodes at each of 5 points per trial. The
# study goes under agents/logs/v2/optuna/; the zoo prints the best trial's hyperparameters.
# Usage: agents/scripts/tune_ppo.sh ENV_ID   e.g. tune_ppo.sh ghc_gym/KukaCrossing-v1
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}" OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
conf="$(python -c 'import ghc_gym.training.config as c; print(c.default_conf_file("ppo"))')"
python -m rl_zoo3.train --algo ppo --env "$1" --gym-packages ghc_gym --conf-file "$conf" \
  -optimize --n-trials 20 --n-timesteps 50000 --sampler tpe --pruner median --n-evaluations 5 \
  --eval-episodes 5 --n-jobs 1 --num-threads 1 --seed 500 -f agents/logs/v2/optuna \
  --optimization-log-path agents/logs/v2/optuna/"${1//\//-}"
