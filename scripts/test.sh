#!/usr/bin/env bash
# Second README command: set everything up, then run the test suite (CI runs exactly this).
#   bash scripts/test.sh          the default suite (minutes), then its wall-clock checks
#   bash scripts/test.sh --all    also the integration tests (marker `integration`: the wheel install,
#                                 the long kill chains, the Ray sweep, five full demos)
# Other arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
markers="not slow and not realtime and not integration"
realtime="realtime and not slow and not integration"
if [ "${1:-}" = "--all" ]; then
    shift
    markers="not slow and not realtime"
    realtime="realtime and not slow"
fi
bash scripts/setup.sh
export MUJOCO_GL=${MUJOCO_GL:-egl}
# one worker per core; tests sharing an expensive fixture stay on one worker (tests/conftest.py);
# the 20 slowest tests are listed at the end; then the wall-clock checks (the LCM bridge's 50 Hz
# and 20 ms deadlines) alone, on an idle machine
status=0
.venv/bin/python -m pytest -q -n "${ARRL_TEST_WORKERS:-auto}" --dist loadgroup --durations=20 -m "$markers" "$@" || status=$?
.venv/bin/python -m pytest -q -m "$realtime" "$@" || { code=$?; [ "$code" -eq 5 ] || status=$code; }  # 5: none selected
exit "$status"
