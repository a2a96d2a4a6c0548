#!/usr/bin/env bash
# Sets up the machine if needed, then runs the test suite: everything under EGL, then the tests of what renders
# again under OSMesa (the backend is fixed per process, so each backend gets its own pytest run): the envs, their
# scripts and task sets, data collection, and the oracle playing in spawned workers (where an OSMesa context freed by
# the garbage collector once broke the next env's frames). The evaluator's bookkeeping, the models, the published
# results and the docs do not depend on the backend and run once. Extra arguments go to both pytest runs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
echo "=== tests under MUJOCO_GL=egl ==="
MUJOCO_GL=egl PYOPENGL_PLATFORM=egl .venv/bin/python -m pytest -q -p no:cacheprovider --timeout 600 "$@"
echo "=== rendering tests under MUJOCO_GL=osmesa ==="
MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa .venv/bin/python -m pytest -q -p no:cacheprovider --timeout 600 \
  tests/test_gl_backend.py tests/test_envs.py tests/test_corpus_envs.py tests/test_robosuite_push.py \
  tests/test_robosuite_push_v2.py tests/test_robodesk.py tests/test_robodesk_scripts.py tests/test_metaworld.py \
  tests/test_metaworld_experts.py tests/test_task_sets.py tests/test_data_gen.py tests/test_vp2_models.py "$@"
