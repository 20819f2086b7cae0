#!/usr/bin/env bash
# The held-out rows of the expected-priority play of the committed PPO hierarchy models
# (sb3-expected[T]:PATH; T and the models from select_temperature.sh's selection evaluation),
# beside the env's tuned rule and best fixed order (whose returns the results table checks against
# its own), into agents/results/v2/<EnvName>/extra_expected/; 10 episodes from seed 1000.
#   agents/scripts/evaluate_expected.sh ENV_ID BEST_FIXED_ORDER   e.g. ghc_gym/KukaForce-v2 "1>3"
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
env_id="$1"; fixed="$2"; name="${env_id#ghc_gym/}"
read -r temperature rule models < <(python - "$env_id" <<'PY'
import json, sys
env_id = sys.argv[1]
selection = "agents/results/v2/selection/expected_priorities"
chosen = json.load(open(f"{selection}/chosen.json"))[env_id]
if chosen is None:
    raise SystemExit(f"{env_id}: no temperature met the jerk bound on the selection seeds")
rule = json.load(open("agents/results/v2/rules/tuned_rules.json"))[env_id]["spec"]
played = json.load(open(f"{selection}/{env_id.split('/')[1]}/results.json"))["results"]
models = next(r["policy"] for r in played if r["policy"].startswith("sb3:"))[len("sb3:"):]
print(f"{chosen:g}", rule, models)
PY
)
ghc-gym evaluate --env "$env_id" --env-kwargs "{}" --episodes 10 --seed 1000 --no-figures \
  --out "agents/results/v2/$name/extra_expected" --policy "$rule" --policy "fixed:$fixed" \
  --policy "sb3-expected[$temperature]:$models"
