#!/usr/bin/env bash
# First README command: set everything up, then run the main job:
#  1. `arrl train` with its quick preset (ARRL: ARS linear residual + CMA, Rose, additive residual, trained on
#     the randomised robot randomised:0.1; about 30 min on 2 cores) into runs/quick-ars-cmaes-rose-s0
#     (a killed run resumes from its last checkpoint; a finished one is kept);
#  2. `arrl evaluate` of its best policy beside its theta' alone, on randomised:0.1 and on nominal;
#  3. the full multi-modal run with that policy (trot, stand up, walk on two legs, back onto four,
#     trot on), with video and timeline figure in out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL=${MUJOCO_GL:-egl}
RUN=runs/quick-ars-cmaes-rose-s0
if [ -f "$RUN/summary.json" ]; then
    echo "training: $RUN is complete; delete it to train again"
elif [ -f "$RUN/config.json" ]; then
    .venv/bin/arrl train --out "$RUN" --resume
else
    .venv/bin/arrl train --out "$RUN"
fi
for profile in randomised:0.1 nominal; do
    .venv/bin/arrl evaluate --run "$RUN" --profile "$profile" --episodes 10
done
mkdir -p out
.venv/bin/arrl demo --policy "$RUN" --seed 0 --video out/demo.mp4 --figure out/demo_timeline.png
