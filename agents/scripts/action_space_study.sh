#!/usr/bin/env bash
# The action-space study on one env.
#   train ENV LAYER...: PPO in each layer with its tuned settings (agents/action_space_runs.py),
#          3 seeds x 300k env steps, one layer after the other. Two of these at once on 2 cores:
#            agents/scripts/action_space_study.sh train ghc_gym/KukaObstacle-v2 hierarchies joint_target
#            agents/scripts/action_space_study.sh train ghc_gym/KukaObstacle-v2 task_target torque
#   evaluate ENV: every layer's runs, the learning table's PPO (registered set-up), the tuned rule
#          and the three best fixed orders of the learning table, 10 held-out episodes from seed
#          1000; then the learning curves and the tables (agents/results/action_spaces/study/).
#   collect ENV [LAYER...]: copy the runs of the given layers (default: every layer) into
#          agents/results/action_spaces/study/runs/ (their configurations, evaluations and timings;
#          the final model of the seed with the best held-out mean return, from the evaluation
#          above). Name the layers trained again, so that the others' models are not re-saved.
#   collect-real ENV: copy the real preset's runs (below) into
#          agents/results/action_spaces/real/runs/{real,real_randomised}/<layer>/, each with its
#          final model (one seed per layer and group).
#   real ENV LAYER...: under the real preset (gravity, datasheet limits), per layer one PPO (seed 0,
#          300k steps, the tuned settings) trained nominal and one trained randomised: link masses
#          and inertias x U[0.7, 1.3] per episode, encoder-like noise 1 mrad and 0.01 rad/s.
#   conditions ENV: those runs, the tuned rule and the three best fixed orders (chosen under the
#          real preset on the selection seeds 500-504) under each condition of
#          agents/action_spaces.py, 10 held-out episodes from seed 1000
#          (agents/results/action_spaces/real/<EnvName>/).
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
mode="$1"; env_id="$2"; shift 2
name="${env_id#ghc_gym/}"; zoo="${env_id//\//-}"
logs=agents/logs/action_spaces
out=agents/results/action_spaces
randomised='{"preset": "real", "mass_mismatch": 0.3, "q_noise": 0.001, "v_noise": 0.01}'
layers=(hierarchies task_target joint_target torque)
case "$mode" in
  train)
    for layer in "$@"; do
      python agents/action_space_runs.py --env "$env_id" --layer "$layer" --seed 0 1 2 --steps 300000
    done ;;
  real)
    for layer in "$@"; do
      python agents/action_space_runs.py --env "$env_id" --layer "$layer" --seed 0 --steps 300000 \
        --env-kwargs '{"preset": "real"}' --log-folder "$logs/real"
      python agents/action_space_runs.py --env "$env_id" --layer "$layer" --seed 0 --steps 300000 \
        --env-kwargs "$randomised" --log-folder "$logs/real_randomised"
    done ;;
  evaluate)
    policies=()
    for layer in "${layers[@]}"; do
      if compgen -G "$logs/study/$layer/ppo/${zoo}_*" > /dev/null; then
        policies+=(--policy "sb3:$logs/study/$layer/ppo/${zoo}_*")
      fi
    done
    policies+=(--policy "sb3:agents/results/v2/runs/ppo/${zoo}_*")
    while IFS= read -r spec; do policies+=(--policy "$spec"); done < <(python - "$name" <<'PY'
import json, sys
sys.path.insert(0, "agents")
from action_space_table import best_distinct
# The tuned rule and the three best fixed orders (distinct returns) of the learning table.
name = sys.argv[1]
rules = json.load(open("agents/results/v2/rules/tuned_rules.json"))
table = json.load(open(f"agents/results/v2/{name}/results.json"))
print(rules[table["env_id"]]["spec"])
print("\n".join(best_distinct({r["policy"]: r["iqm"] for r in table["results"]}, "fixed:", 3)))
PY
)
    ghc-gym evaluate --env "$env_id" --env-kwargs '{}' --episodes 10 --seed 1000 --no-figures \
      --out "$out/study/$name" "${policies[@]}"
    python agents/action_space_curves.py --log-folder "$logs/study" --out "$out/study"
    python agents/action_space_table.py --results "$out/study" ;;
  collect)
    chosen=("$@"); [ ${#chosen[@]} -gt 0 ] || chosen=("${layers[@]}")
    for layer in "${chosen[@]}"; do
      compgen -G "$logs/study/$layer/ppo/${zoo}_*" > /dev/null || continue
      best="$(python - "$out/study/$name/results.json" "sb3:$logs/study/$layer/ppo/${zoo}_*" <<'PY'
import glob, json, sys
# The run (in the evaluation's glob order) with the best mean held-out return.
results, spec = sys.argv[1:]
returns = json.load(open(results))["episode_returns"][spec]
runs = sorted(glob.glob(spec.removeprefix("sb3:")))
assert len(runs) == len(returns), (runs, len(returns))
means = [sum(r) / len(r) for r in returns]
print(runs[means.index(max(means))].rsplit("/", 1)[1])
PY
)"
      runs=()
      for run in "$logs/study/$layer/ppo/${zoo}_"*; do runs+=("ppo/$(basename "$run")"); done
      agents/scripts/collect.sh --logs "$logs/study/$layer" --dest "$out/study/runs/$layer" \
        --model "$best" "${runs[@]}"
      echo "collected $layer: ${runs[*]} (model: $best)"
    done ;;
  collect-real)
    for group in real real_randomised; do
      for layer in "${layers[@]}"; do
        compgen -G "$logs/$group/$layer/ppo/${zoo}_*" > /dev/null || continue
        runs=(); models=()
        for run in "$logs/$group/$layer/ppo/${zoo}_"*; do
          runs+=("ppo/$(basename "$run")"); models+=(--model "$(basename "$run")")
        done
        agents/scripts/collect.sh --logs "$logs/$group/$layer" --dest "$out/real/runs/$group/$layer" \
          "${models[@]}" "${runs[@]}"
        echo "collected $group $layer: ${runs[*]}"
      done
    done ;;
  conditions)
    policies=()
    for group in real real_randomised; do
      for layer in "${layers[@]}"; do
        if compgen -G "$logs/$group/$layer/ppo/${zoo}_*" > /dev/null; then
          policies+=(--policy "sb3:$logs/$group/$layer/ppo/${zoo}_*")
        fi
      done
    done
    while IFS= read -r spec; do policies+=(--policy "$spec"); done < <(python - "$env_id" <<'PY'
import json, sys
# The tuned rule, and the three best fixed orders (distinct returns) under the real preset on the
# selection seeds 500-504.
import gymnasium as gym
import ghc_gym  # noqa: F401
from ghc_gym.training.evaluate import evaluate
sys.path.insert(0, "agents")
from action_space_table import best_distinct
env_id = sys.argv[1]
print(json.load(open("agents/results/v2/rules/tuned_rules.json"))[env_id]["spec"])
specs = [f"fixed:{h}" for h in gym.make(env_id).unwrapped.hierarchy_choices]
rows = evaluate(specs, env_id=env_id, env_kwargs={"preset": "real"}, episodes=5, seed=500, verbose=False)
print("\n".join(best_distinct({r["policy"]: r["iqm"] for r in rows}, "fixed:", 3)))
PY
)
    python agents/action_spaces.py --env "$env_id" --env-kwargs '{"preset": "real"}' \
      --episodes 10 --seed 1000 --out "$out/real/$name" "${policies[@]}" ;;
  *)
    echo "usage: $0 train|real ENV_ID LAYER... | collect ENV_ID [LAYER...] | evaluate|collect-real|conditions ENV_ID" >&2; exit 2 ;;
esac
