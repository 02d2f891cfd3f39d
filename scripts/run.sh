#!/usr/bin/env bash
# First README command: set everything up, then run the main job, the full multi-modal run
# (trot, stand up, walk on two legs, back onto four, trot on). Outputs go to out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL=${MUJOCO_GL:-egl}
mkdir -p out
.venv/bin/arrl demo --seed 0 --video out/demo.mp4 --figure out/demo_timeline.png
