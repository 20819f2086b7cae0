#!/usr/bin/env bash
# Choose the temperature of the expected-priority play of the PPO hierarchy policies
# (sb3-expected[T]:PATH) on selection seeds 500-509: each env's committed PPO models, its tuned rule
# (agents/results/v2/rules/tuned_rules.json) and the models' own choices (sb3:) on the same
# episodes; agents/select_temperature.py then picks, per env, the temperature with the highest IQM
# whose joint jerk is at most 1.5x the rule's. evaluate_expected.sh plays the same models.
#   agents/scripts/select_temperature.sh [ENV_ID ...]   (default: the six envs below; the jerk bound
#   is a target where a learned policy beats the rule, the obstacle, crossing and force envs)
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
OUT=agents/results/v2/selection/expected_priorities
RUNS=agents/results/v2/runs/ppo
# The models of each env: the protocol's 300k-step runs, on the switch envs the 600k-step ones.
declare -A MODELS=([ghc_gym/KukaPrioritySwitch-v2]=agents/results/v2/runs/ppo_600k
                   [ghc_gym/KukaPrioritySwitchRandom-v1]=agents/results/v2/runs/ppo_600k)
TEMPERATURES="0.75 1 1.25 1.5 2"
envs=("$@")
[ ${#envs[@]} -eq 0 ] && envs=(ghc_gym/KukaObstacle-v2 ghc_gym/KukaForce-v2 ghc_gym/KukaCrossing-v1
                                ghc_gym/KukaLemniscate-v2 ghc_gym/KukaPrioritySwitch-v2
                                ghc_gym/KukaPrioritySwitchRandom-v1)
for env in "${envs[@]}"; do
  name=${env#ghc_gym/}
  runs=${MODELS[$env]:-$RUNS}
  rule=$(python -c 'import json, sys; print(json.load(open(sys.argv[1]))[sys.argv[2]]["spec"])' \
         agents/results/v2/rules/tuned_rules.json "$env")
  specs=(--policy "$rule" --policy "sb3:$runs/ghc_gym-${name}_*")
  for t in $TEMPERATURES; do specs+=(--policy "sb3-expected[$t]:$runs/ghc_gym-${name}_*"); done
  ghc-gym evaluate --env "$env" --env-kwargs "{}" --episodes 10 --seed 500 --no-figures \
    --out "$OUT/$name" "${specs[@]}"
done
python agents/select_temperature.py "$OUT"
