#!/usr/bin/env bash
# Sets up the machine if needed, then runs the project's main job: the committed AdaWorld and action-agnostic
# checkpoints and the simulator oracle planning on the documented subset of the vp2 suite (scripts/evaluate.sh),
# ending with the success table normalized by the oracle (out/main/table.md, report.html). Resumable: run it again
# after a stop and it goes on where it was.
set -euo pipefail
cd "$(dirname "$0")/.."
exec bash scripts/evaluate.sh
