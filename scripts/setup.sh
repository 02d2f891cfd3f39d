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
# Xvfb and xdotool: the live viewer's test (tests/test_play.py) runs `arrl play` on a virtual screen
# and types keys into it; where they cannot be installed, that test is skipped and says why
if ! command -v Xvfb >/dev/null || ! command -v xdotool >/dev/null; then
  sudo=""
  [ "$(id -u)" = 0 ] || sudo="sudo -n"
  if command -v apt-get >/dev/null && { [ -z "$sudo" ] || sudo -n true 2>/dev/null; }; then
    { $sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq \
        xvfb xdotool libgl1 libglx-mesa0 libgl1-mesa-dri >/dev/null; } \
      || echo "setup: could not install xvfb and xdotool with apt; the viewer test will be skipped" >&2
  else
    echo "setup: no apt-get as root; xvfb and xdotool not installed, the viewer test will be skipped" >&2
  fi
fi
