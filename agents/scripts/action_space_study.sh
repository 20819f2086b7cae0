#!/usr/bin/env bash
# The action-space study on one env.
#   train: PPO in each given layer with its tuned settings (agents/action_space_runs.py), 3 seeds x
#          300k env steps, one layer after the other. Two of these at once on 2 cores, e.g.
#            agents/scripts/action_space_study.sh train ghc_gym/KukaObstacle-v2 hierarchies joint_target
#            agents/scripts/action_space_study.sh train ghc_gym/KukaObstacle-v2 task_target torque
#   evaluate: every layer's runs, the learning table's PPO (registered set-up), the tuned rule and
#          the three best fixed orders of the learning table, 10 held-out episodes from seed 1000;
#          then the learning curves and the tables (agents/results/action_spaces/study/).
#            agents/scripts/action_space_study.sh evaluate ghc_gym/KukaObstacle-v2
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
mode="$1"; env_id="$2"; shift 2
name="${env_id#ghc_gym/}"; zoo="${env_id//\//-}"
study=agents/logs/action_spaces/study
out=agents/results/action_spaces/study
if [ "$mode" = train ]; then
  for layer in "$@"; do
    python agents/action_space_runs.py --env "$env_id" --layer "$layer" --seed 0 1 2 --steps 300000
  done
  exit 0
fi
[ "$mode" = evaluate ] || { echo "usage: $0 train|evaluate ENV_ID [LAYER ...]" >&2; exit 2; }
policies=()
for layer in hierarchies task_target joint_target torque; do
  if compgen -G "$study/$layer/ppo/${zoo}_*" > /dev/null; then
    policies+=(--policy "sb3:$study/$layer/ppo/${zoo}_*")
  fi
done
policies+=(--policy "sb3:agents/results/v2/runs/ppo/${zoo}_*")
while IFS= read -r spec; do policies+=(--policy "$spec"); done < <(python - "$name" <<'PY'
import json, sys
# The tuned rule and the three best fixed orders (distinct returns) of the learning table.
name = sys.argv[1]
rules = json.load(open("agents/results/v2/rules/tuned_rules.json"))
table = json.load(open(f"agents/results/v2/{name}/results.json"))
print(rules[table["env_id"]]["spec"])
fixed, seen = [], set()
for r in sorted(table["results"], key=lambda r: -r["iqm"]):
    if r["policy"].startswith("fixed:") and round(r["iqm"], 6) not in seen and len(fixed) < 3:
        seen.add(round(r["iqm"], 6))
        fixed.append(r["policy"])
print("\n".join(fixed))
PY
)
ghc-gym evaluate --env "$env_id" --env-kwargs '{}' --episodes 10 --seed 1000 --no-figures \
  --out "$out/$name" "${policies[@]}"
python agents/action_space_curves.py --log-folder "$study" --out "$out"
python agents/action_space_table.py --results "$out"
