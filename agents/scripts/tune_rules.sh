#!/usr/bin/env bash
# Tune the scripted rules' thresholds on selection seeds 500-519 (agents/tune_rules.py).
set -euo pipefail
cd "$(dirname "$0")/../.."
export MUJOCO_GL="${MUJOCO_GL:-egl}"
python agents/tune_rules.py --out agents/results/v2/rules --episodes 20 "$@"
