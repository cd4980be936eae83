#!/bin/bash
# One training lane of the flow study (bench/results_flow.py): claims the next unclaimed network
# (mkdir is atomic) and trains it to the pause point with the study's exact flags, so the
# study's next run finds it done. Start one lane per free core; each resumes a killed run.
# Usage: bench/flow_lane.sh [STOP_AT [MODELS...]]
set -u
cd "$(dirname "$0")/.."
STOP=${1:-5000}; shift || true
MODELS=${*:-attmidflownext32 midflownext32 attflownext32 flownext32 flownets}
RUNS=runs/flow_long
mkdir -p $RUNS/claims
for m in $MODELS; do
  mkdir $RUNS/claims/$m.$STOP 2>/dev/null || continue
  OUT=$RUNS/$m; R=""; [ -f $OUT/last.ckpt ] && R="--resume"
  echo "$(date +%T) lane $$: $m to step $STOP"
  OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python -m miburi flow train --model $m --width 0.25 \
    --dataset chairs:data/chairs_study:train --val chairs:data/chairs_study:test --val-limit 100 --steps 20000 \
    --batch 8 --crop 128x192 --schedule scaled --lr 0.0003 --seed 0 --val-every 1000 --stop-at $STOP \
    --out $OUT --quiet --threads 1 $R >> $RUNS/$m.log 2>&1
  echo "$(date +%T) lane $$: $m exit $?"
done
