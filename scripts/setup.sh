#!/usr/bin/env bash
# Create .venv (if missing) and install the project with its test tools. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
# torch first and pinned: an unpinned torch pulls a multi-GB CUDA build (a CPU wheel is on disk here)
.venv/bin/python -m pip install --quiet torch==2.13.0
# ray: the sweep's Ray backend is tested against a local instance (tests/test_sweep.py);
# lcm: the LCM bridge is tested over LCM's in-process memq:// bus (tests/test_lcm_bridge.py);
# docs: the docs site is built with mkdocs --strict (tests/test_docs.py)
.venv/bin/python -m pip install --quiet -e ".[dev,ray,lcm,docs]"
