#!/usr/bin/env bash
# Sets up the machine if needed, then runs the test suite once per headless GL backend (the backend is fixed per
# process, so each backend gets its own pytest run). Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
for backend in egl osmesa; do
  echo "=== tests under MUJOCO_GL=$backend ==="
  MUJOCO_GL=$backend PYOPENGL_PLATFORM=$backend .venv/bin/python -m pytest -q -p no:cacheprovider --timeout 600 "$@"
done
