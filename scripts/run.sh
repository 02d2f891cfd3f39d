#!/usr/bin/env bash
# First README command: set everything up, then run the main job. Outputs go to out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL=${MUJOCO_GL:-egl}
mkdir -p out
.venv/bin/arrl model
.venv/bin/arrl stand --mode quadruped --seconds 10 --seed 0
.venv/bin/arrl render --pose quadruped --out out/quadruped.png
.venv/bin/arrl render --pose biped --out out/biped.png
