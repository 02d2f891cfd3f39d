#!/usr/bin/env bash
# First README command: set everything up, then run the main job:
#  1. `arrl train` with its quick preset (ARRL, TD3 + CMA, Rose; about 25 min on 2 cores) into
#     runs/quick-td3-cmaes-rose-s0 (a killed run resumes from its last checkpoint; a finished one is kept);
#  2. the full multi-modal run with that run's best policy (trot, stand up, walk on two legs,
#     back onto four, trot on), with video and timeline figure in out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL=${MUJOCO_GL:-egl}
RUN=runs/quick-td3-cmaes-rose-s0
if [ -f "$RUN/summary.json" ]; then
    echo "training: $RUN is complete; delete it to train again"
elif [ -f "$RUN/config.json" ]; then
    .venv/bin/arrl train --out "$RUN" --resume
else
    .venv/bin/arrl train --out "$RUN"
fi
.venv/bin/arrl evaluate --run "$RUN" --episodes 5
mkdir -p out
.venv/bin/arrl demo --policy "$RUN" --seed 0 --video out/demo.mp4 --figure out/demo_timeline.png
