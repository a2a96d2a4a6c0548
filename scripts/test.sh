#!/usr/bin/env bash
# Sets up the machine if needed, then runs the test suite: everything under EGL, then the tests that check frames
# (marked ``renders``) again under OSMesa, one env per family (tests/conftest.py): the backend is fixed per process, so
# each gets its own pytest run. Test files are spread over one pytest-xdist process per core (TEST_WORKERS=N to choose;
# a file's tests stay together, sharing its fixtures), each with one torch thread. Extra arguments go to both runs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
PARALLEL=(-n "${TEST_WORKERS:-auto}" --dist loadfile)
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}  # two 2-thread torch jobs on two cores run several times slower
echo "=== tests under MUJOCO_GL=egl ==="
MUJOCO_GL=egl PYOPENGL_PLATFORM=egl .venv/bin/python -m pytest -q -p no:cacheprovider --timeout 600 "${PARALLEL[@]}" "$@"
echo "=== rendering tests under MUJOCO_GL=osmesa ==="
MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa .venv/bin/python -m pytest -q -p no:cacheprovider --timeout 600 \
  -m "renders and not slow" "${PARALLEL[@]}" "$@"
