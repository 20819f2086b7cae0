#!/usr/bin/env bash
# The held-out rows of the expected-priority play of the committed PPO hierarchy models
# (sb3-expected[T]:PATH, T chosen on selection seeds by select_temperature.sh), beside the env's
# tuned rule and best fixed order (whose returns the results table checks against its own), into
# agents/results/v2/<EnvName>/extra_expected/; 10 episodes from seed 1000.
#   agents/scripts/evaluate_expected.sh ENV_ID BEST_FIXED_ORDER   e.g. ghc_gym/KukaForce-v2 "1>3"
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
env_id="$1"; fixed="$2"; name="${env_id#ghc_gym/}"
read -r temperature rule < <(python - "$env_id" <<'PY'
import json, sys
env_id = sys.argv[1]
chosen = json.load(open("agents/results/v2/selection/expected_priorities/chosen.json"))[env_id]
if chosen is None:
    raise SystemExit(f"{env_id}: no temperature met the jerk bound on the selection seeds")
rule = json.load(open("agents/results/v2/rules/tuned_rules.json"))[env_id]["spec"]
print(f"{chosen:g}", rule)
PY
)
runs=agents/results/v2/runs/ppo
case "$env_id" in  # the switch envs' 600k-step models
  ghc_gym/KukaPrioritySwitch-v2|ghc_gym/KukaPrioritySwitchRandom-v1) runs=agents/results/v2/runs/ppo_600k ;;
esac
ghc-gym evaluate --env "$env_id" --env-kwargs "{}" --episodes 10 --seed 1000 --no-figures \
  --out "agents/results/v2/$name/extra_expected" --policy "$rule" --policy "fixed:$fixed" \
  --policy "sb3-expected[$temperature]:$runs/ghc_gym-${name}_*"
