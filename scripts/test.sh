#!/usr/bin/env bash
# Sets up the machine if needed, then runs the test suite: everything under EGL, then everything that renders again
# under OSMesa (the backend is fixed per process, so each backend gets its own pytest run; the model tests, the
# published-results check and the docs build render nothing and run once). Extra arguments go to both pytest runs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
echo "=== tests under MUJOCO_GL=egl ==="
MUJOCO_GL=egl PYOPENGL_PLATFORM=egl .venv/bin/python -m pytest -q -p no:cacheprovider --timeout 600 "$@"
echo "=== rendering tests under MUJOCO_GL=osmesa ==="
MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa .venv/bin/python -m pytest -q -p no:cacheprovider --timeout 600 \
  --ignore tests/test_adaworld_robot.py --ignore tests/test_applications.py --ignore tests/test_publish.py \
  --deselect tests/test_scale_out.py::test_two_gloo_processes_follow_the_one_process_loss_curve_and_resume_across_sizes \
  "$@"
