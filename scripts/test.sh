#!/usr/bin/env bash
# Second README command: set everything up, then run the test suite (CI runs exactly this).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL=${MUJOCO_GL:-egl}
# one worker per core; tests sharing an expensive fixture stay on one worker (tests/conftest.py);
# then the wall-clock checks (the LCM bridge's 50 Hz and 20 ms deadlines) alone, on an idle machine
status=0
.venv/bin/python -m pytest -q -n "${ARRL_TEST_WORKERS:-auto}" --dist loadgroup -m "not slow and not realtime" "$@" || status=$?
.venv/bin/python -m pytest -q -m "realtime and not slow" "$@" || { code=$?; [ "$code" -eq 5 ] || status=$code; }  # 5: none selected
exit "$status"
