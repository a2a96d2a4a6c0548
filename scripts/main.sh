#!/usr/bin/env bash
# Sets up the machine if needed, then runs the project's main job. For now: a short GIF of every registered task.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/sim-envs gallery --out out/gallery "$@"
