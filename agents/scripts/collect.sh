#!/usr/bin/env bash
# Copy finished runs of a log folder into the repository: every run's configuration, evaluations
# and timing; the final model only for the runs named with --model (the best seed of each
# algorithm and set-up).
# Usage: agents/scripts/collect.sh [--logs DIR] [--dest DIR] [--model RUN_NAME]... ALGO/RUN_NAME...
#   (defaults: --logs agents/logs/v2 --dest agents/results/v2/runs)
#   e.g. collect.sh --model ghc_gym-KukaObstacle-v2_1 ppo/ghc_gym-KukaObstacle-v2_1 ppo/ghc_gym-KukaObstacle-v2_2
#        collect.sh --logs agents/logs/action_spaces/study/torque \
#          --dest agents/results/action_spaces/study/runs/torque ppo/ghc_gym-KukaObstacle-v2_1
set -euo pipefail
cd "$(dirname "$0")/../.."
logs_dir=agents/logs/v2
dest_dir=agents/results/v2/runs
models=()
while [ $# -gt 0 ]; do
  case "$1" in
    --logs) logs_dir="$2"; shift 2 ;;
    --dest) dest_dir="$2"; shift 2 ;;
    --model) models+=("$2"); shift 2 ;;
    *) break ;;
  esac
done
for run in "$@"; do
  src="$logs_dir/$run"; dst="$dest_dir/$run"; name="$(basename "$run")"; env="${name%_*}"
  mkdir -p "$dst/$env"
  cp "$src/evaluations.npz" "$src/timing.json" "$dst/"
  cp "$src/$env/config.yml" "$src/$env/vecnormalize.pkl" "$dst/$env/"
  # the command line as the repository sees it: paths relative to the checkout
  logs="$(readlink -f "$logs_dir")"
  sed -e "s#$logs#$logs_dir#g" -e "s#$(pwd)/##g" "$src/$env/args.yml" > "$dst/$env/args.yml"
  for m in "${models[@]:-}"; do
    if [ "$m" = "$name" ]; then
      # the model as trained, its tensorboard path relative to the checkout
      python - "$src/$env.zip" "$dst/$env.zip" "$(basename "$(dirname "$run")")" "$logs_dir" <<'PY'
import sys
from ghc_gym.training.train import algo_class
src, dst, algo, logs = sys.argv[1:]
model = algo_class(algo).load(src, device="cpu")
model.tensorboard_log = f"{logs}/tensorboard/" + src.rsplit("/", 1)[1][: -len(".zip")]
model.save(dst)
PY
    fi
  done
done
