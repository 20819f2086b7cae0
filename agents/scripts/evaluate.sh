#!/usr/bin/env bash
# The held-out table of one learning set-up: every fixed order of the env's hierarchy layer, the
# tuned rule (agents/results/v2/rules/tuned_rules.json, from tune_rules.sh), random, and every
# learned run of agents/logs/v2 for it (one policy per training seed); 10 episodes from seed 1000.
# Usage: agents/scripts/evaluate.sh ENV_ID   e.g. evaluate.sh ghc_gym/KukaObstacle-v2
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
env_id="$1"; name="${env_id#ghc_gym/}"; zoo="${env_id//\//-}"
policies=()
while IFS= read -r spec; do policies+=(--policy "$spec"); done < <(python - "$env_id" <<'PY'
import json, sys
from pathlib import Path
import gymnasium as gym
import ghc_gym  # noqa: F401
env_id = sys.argv[1]
for h in gym.make(env_id).unwrapped.hierarchy_choices:
    print(f"fixed:{h}")
tuned = Path("agents/results/v2/rules/tuned_rules.json")
rules = json.loads(tuned.read_text()) if tuned.is_file() else {}
print(rules.get(env_id, {}).get("spec", "scripted"))
print("random")
PY
)
for algo in ppo sac dqn; do
  if compgen -G "agents/logs/v2/$algo/${zoo}_*" > /dev/null; then
    policies+=(--policy "sb3:agents/logs/v2/$algo/${zoo}_*")
  fi
done
if compgen -G "agents/logs/v2/cmaes/${name}_*" > /dev/null; then
  policies+=(--policy "cmaes:agents/logs/v2/cmaes/${name}_*")
fi
ghc-gym evaluate --env "$env_id" --episodes 10 --seed 1000 --out "agents/results/v2/$name" "${policies[@]}"
