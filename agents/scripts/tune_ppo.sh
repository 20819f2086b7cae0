#!/usr/bin/env bash
# Tune PPO's hyperparameters with the zoo's Optuna on one learning set-up: 20 trials of 50k env
# steps, TPE sampler (5 random trials first), median pruner, 5 evaluation episodes at each of 5
# points per trial on an evaluation env seeded 500 (selection seeds, never the held-out 1000+).
# The study is kept in agents/logs/v2/optuna/<env>.db: running the script again resumes it up to
# 20 trials in all (a trial cut off by a stopped run is marked failed and run again; one tuning per
# env at a time). The sampler is seeded again on a resume, so a study stopped within its 5 random
# start-up trials repeats their points; stopped later, TPE samples from the whole history.
# The zoo prints the best trial's hyperparameters and writes its report under agents/logs/v2/optuna/ppo/.
# Usage: agents/scripts/tune_ppo.sh ENV_ID   e.g. tune_ppo.sh ghc_gym/KukaCrossing-v1
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}" OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
name="${1//\//-}"
folder=agents/logs/v2/optuna
storage="sqlite:///$folder/$name.db"
mkdir -p "$folder"
exec 9>"$folder/$name.lock"
flock -n 9 || { echo "tune_ppo.sh: a tuning of $1 is running already ($folder/$name.lock)" >&2; exit 1; }
python - "$storage" "$name" <<'PY'
import sys

import optuna
from optuna.trial import TrialState

storage, name = sys.argv[1:]
try:
    study = optuna.load_study(study_name=name, storage=storage)
except KeyError:
    sys.exit(0)  # a new study
for trial in study.get_trials(states=[TrialState.RUNNING]):
    study.tell(trial.number, state=TrialState.FAIL)
    print(f"trial {trial.number} was cut off: marked failed")
PY
conf="$(python -c 'import ghc_gym.training.config as c; print(c.default_conf_file("ppo"))')"
python -m rl_zoo3.train --algo ppo --env "$1" --gym-packages ghc_gym --conf-file "$conf" \
  -optimize --n-trials 20 --max-total-trials 20 --n-timesteps 50000 --sampler tpe --pruner median \
  --n-startup-trials 5 --n-evaluations 5 --eval-episodes 5 --n-jobs 1 --num-threads 1 --seed 500 \
  --storage "$storage" --study-name "$name" --no-optim-plots -f "$folder" \
  --optimization-log-path "$folder/$name"
