#!/usr/bin/env bash
# Copy the runs of agents/logs into agents/results/runs: every run's config.yml and evaluations.npz
# (the learning curves), CMA-ES's best_profile.json, and the final model (model.zip and
# vecnormalize.pkl) of the runs named as arguments (paths relative to agents/logs), e.g.
#   collect_runs.sh ppo/KukaObstacle-v1_2 random_phases/ppo/KukaPrioritySwitch-v1_1
set -euo pipefail
cd "$(dirname "$0")/../.."
src=agents/logs; dst=agents/results/runs
find "$src" -name config.yml | while read -r config; do
  run=$(dirname "$config"); rel=${run#"$src"/}
  mkdir -p "$dst/$rel"
  for f in config.yml evaluations.npz best_profile.json; do
    if [ -f "$run/$f" ]; then cp "$run/$f" "$dst/$rel/"; fi
  done
done
for rel in "$@"; do
  for f in model.zip vecnormalize.pkl; do
    if [ -f "$src/$rel/$f" ]; then cp "$src/$rel/$f" "$dst/$rel/"; fi
  done
done
ghc-gym curves --log-folder "$dst" --out agents/results/curves
