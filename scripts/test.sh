#!/usr/bin/env bash
# Second README command: set everything up, then run the test suite (CI runs exactly this).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL=${MUJOCO_GL:-egl}
# one worker per core; tests sharing an expensive fixture stay on one worker (tests/conftest.py)
exec .venv/bin/python -m pytest -q -n "${ARRL_TEST_WORKERS:-auto}" --dist loadgroup "$@"
