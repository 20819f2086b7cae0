#!/usr/bin/env bash
# The KukaPrioritySwitch-v1 tables, in the set-up the PPO runs trained in (250 Hz control, a
# decision every 0.1 s, 500 steps = 50 s). Rows: every fixed strict hierarchy, the two deletions,
# the best constant non-strict priority of search_alpha.sh, the paper schedule, the env's scripted
# rule, random, CMA-ES's best profile (paper phases only: an open-loop profile cannot know random
# phases) and the PPO runs (final models, 3 seeds), over 10 episodes on seeds 1000-1009, which
# no training or model selection used.
# Usage: evaluate_switch.sh [paper|random]   (the phase order: the paper's, or random per episode)
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
phases="${1:-paper}"
if [ "$phases" = random ]; then
  kwargs="{timestep: 0.004, control_substeps: 25, phase_hierarchies: random}"
  out=agents/results/KukaPrioritySwitch-v1-random; runs=agents/logs/random_phases/ppo
else
  kwargs="{timestep: 0.004, control_substeps: 25}"; out=agents/results/KukaPrioritySwitch-v1; runs=agents/logs/ppo
fi
best=$(python -c "import json,sys; print(json.load(open(sys.argv[1]))['ranked'][0]['policy'])" "$out/alpha_search/best.json")
policies=()
for order in "1>2>3" "1>3>2" "2>1>3" "2>3>1" "3>1>2" "3>2>1" "1>3" "2>3"; do policies+=(--policy "fixed:$order"); done
policies+=(--policy "$best" --policy schedule:paper --policy scripted --policy random)
if [ "$phases" = paper ]; then policies+=(--policy "cmaes:agents/logs/cmaes/KukaPrioritySwitch-v1_0"); fi
policies+=(--policy "sb3:$runs/KukaPrioritySwitch-v1_*")
ghc-gym evaluate --env ghc_gym/KukaPrioritySwitch-v1 --env-kwargs "$kwargs" --max-episode-steps 500 \
  --episodes 10 --seed 1000 --out "$out" "${policies[@]}"
