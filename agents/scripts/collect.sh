#!/usr/bin/env bash
# Copy finished runs of agents/logs/v2 into agents/results/v2/runs/ for the repository: every
# run's configuration, evaluations and timing; the final model only for the runs named with
# --model (the best seed of each algorithm and set-up).
# Usage: agents/scripts/collect.sh [--model RUN_NAME]... ALGO/RUN_NAME...
#   e.g. collect.sh --model ghc_gym-KukaObstacle-v2_1 ppo/ghc_gym-KukaObstacle-v2_1 ppo/ghc_gym-KukaObstacle-v2_2
set -euo pipefail
cd "$(dirname "$0")/../.."
models=()
while [ "${1:-}" = --model ]; do models+=("$2"); shift 2; done
for run in "$@"; do
  src="agents/logs/v2/$run"; dst="agents/results/v2/runs/$run"; name="$(basename "$run")"; env="${name%_*}"
  mkdir -p "$dst/$env"
  cp "$src/evaluations.npz" "$src/timing.json" "$dst/"
  cp "$src/$env/config.yml" "$src/$env/vecnormalize.pkl" "$dst/$env/"
  # the command line as the repository sees it: paths relative to the checkout
  logs="$(readlink -f agents/logs/v2)"
  sed -e "s#$logs#agents/logs/v2#g" -e "s#$(pwd)/##g" "$src/$env/args.yml" > "$dst/$env/args.yml"
  for m in "${models[@]:-}"; do
    if [ "$m" = "$name" ]; then
      # the model as trained, its tensorboard path relative to the checkout
      python - "$src/$env.zip" "$dst/$env.zip" "$(basename "$(dirname "$run")")" <<'PY'
import sys
from ghc_gym.training.train import algo_class
src, dst, algo = sys.argv[1:]
model = algo_class(algo).load(src, device="cpu")
model.tensorboard_log = "agents/logs/v2/tensorboard/" + src.rsplit("/", 1)[1][: -len(".zip")]
model.save(dst)
PY
    fi
  done
done
