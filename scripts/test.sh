#!/usr/bin/env bash
# Sets up the machine if needed, then runs the test suite: everything under EGL, then the tests that check frames
# (marked ``renders``) again under OSMesa, one env per family (tests/conftest.py): the backend is fixed per process, so
# each gets its own pytest run. Extra arguments go to both pytest runs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
echo "=== tests under MUJOCO_GL=egl ==="
MUJOCO_GL=egl PYOPENGL_PLATFORM=egl .venv/bin/python -m pytest -q -p no:cacheprovider --timeout 600 "$@"
echo "=== rendering tests under MUJOCO_GL=osmesa ==="
MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa .venv/bin/python -m pytest -q -p no:cacheprovider --timeout 600 \
  -m "renders and not slow" "$@"
