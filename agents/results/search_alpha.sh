#!/usr/bin/env bash
# The constant non-strict search of the tables: 125 priority matrices (each pairwise alpha in
# {0, 0.25, 0.5, 0.75, 1}), 2 episodes each on selection seeds 500-501 (never used by the held-out
# tables), in the set-up of each table. The best spec of each goes into its evaluate_*.sh.
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
python agents/search_alpha.py --env ghc_gym/KukaObstacle-v1 --out agents/results/KukaObstacle-v1/alpha_search
switch=(--env ghc_gym/KukaPrioritySwitch-v1 --max-episode-steps 500)
python agents/search_alpha.py "${switch[@]}" --env-kwargs "{timestep: 0.004, control_substeps: 25}" \
  --out agents/results/KukaPrioritySwitch-v1/alpha_search
python agents/search_alpha.py "${switch[@]}" \
  --env-kwargs "{timestep: 0.004, control_substeps: 25, phase_hierarchies: random}" \
  --out agents/results/KukaPrioritySwitch-v1-random/alpha_search
