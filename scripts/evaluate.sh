#!/usr/bin/env bash
# Evaluates the committed checkpoints (AdaWorld and its action-agnostic twin, checkpoints/) and the simulator oracle
# on the vp2 suite (the full protocol adds the random floor and the optical-flow and discrete latent-action
# conditions, the paper's other two rows), then prints the success table normalized by the oracle (also written as
# table.md/csv, eval_info.json, success.png and report.html beside the results). Every run resumes: stop it at any
# moment and run the same command again.
#
#   bash scripts/evaluate.sh            the main job's subset (SUBSET below), 10-22 minutes on 2 cores (README)
#   FULL=1 bash scripts/evaluate.sh     the full protocol: every instance, seeds 1-4 (days on 2 cores; see README)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
BIN=.venv/bin
WORKERS=${WORKERS:-2}
if [ "${FULL:-0}" = 1 ]; then
  OUT=${OUT:-results/full}; SUBSET="--seeds 1 2 3 4"; TASKS="--suite vp2"
else
  # the main job: the first instance of each task of the paper's table but the slide (800 samples a plan, 4x the
  # others' time), one planner seed
  OUT=${OUT:-out/main}; SUBSET="--first-instances 1 --seeds 1"
  TASKS="--suite vp2/RobosuitePush-v1 vp2/RoboDesk-PushBlue-v1 vp2/RoboDesk-PushGreen-v1 vp2/RoboDesk-PushRed-v1 vp2/RoboDesk-UprightBlockOffTable-v1"
fi
# success counts at any step, so an episode may end at its first solved state: the same success, less time
COMMON="$TASKS $SUBSET --stop-at-success --workers $WORKERS"
# one denoising step, not the checkpoints' two: twice as fast and no worse (32 held-out pushes: the twin 22.00 dB at
# one step, 21.98 at two; AdaWorld 21.94 dB with an action ΔPSNR of 1.06 dB at one step; three steps fall to 19.5 dB)
LEARNED="$COMMON --sampling-steps 1"
$BIN/vp2-eval run --model simulator $COMMON --out $OUT/oracle.jsonl
$BIN/vp2-eval run --model adaworld --checkpoint checkpoints/adaworld $LEARNED --out $OUT/adaworld.jsonl
$BIN/vp2-eval run --model action-agnostic --checkpoint checkpoints/action_agnostic $LEARNED \
  --out $OUT/action_agnostic.jsonl
RESULTS="$OUT/oracle.jsonl $OUT/adaworld.jsonl $OUT/action_agnostic.jsonl"
if [ "${FULL:-0}" = 1 ]; then  # kept out of the main job, which has an hour
  $BIN/vp2-eval run --model random $COMMON --out $OUT/random.jsonl
  $BIN/vp2-eval run --model optical-flow --checkpoint checkpoints/optical_flow $LEARNED --out $OUT/optical_flow.jsonl
  $BIN/vp2-eval run --model adaworld-discrete --checkpoint checkpoints/adaworld_discrete $LEARNED \
    --out $OUT/adaworld_discrete.jsonl
  RESULTS="$RESULTS $OUT/random.jsonl $OUT/optical_flow.jsonl $OUT/adaworld_discrete.jsonl"
fi
$BIN/vp2-eval table $RESULTS --normalize-by $OUT/oracle.jsonl
$BIN/vp2-eval report $OUT --out $OUT/report.html
