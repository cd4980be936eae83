#!/bin/bash
# issue 23 lever: one s4-fine-tuned member alone (half the TSN time of the fusion) at 25 and 15 snippets, on the
# validation (seed 2) and unseen (seed 1) people, from the dis-medium-s4 caches (whole-frame flow)
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
R=docs/records/recognizer/s4ft
for m in 0 1; do for n in 25 15; do
  for s in 2:val:_seed2 1:unseen:_seed1; do
    set -- ${s//:/ }
    .venv/bin/miburi gesture eval --checkpoint runs/lever/s4ft-m$m --dataset miburi:data/miburi_v2_320_seed$1:all \
      --flow-cache data/cache_v2/dis-medium-s4-320p2$3 --snippets $n --json $R/m${m}_$2_s$n.json --quiet
  done
done; done
for m in 0 1; do for n in 25 15; do
  echo "== member $m, $n snippets, validation vs shipped"; .venv/bin/miburi gesture compare $R/val_shipped.json $R/m${m}_val_s$n.json || true
  echo "== member $m, $n snippets, unseen vs shipped"; .venv/bin/miburi gesture compare docs/records/recognizer/rgb-k7/shipped_unseen.json $R/m${m}_unseen_s$n.json || true
done; done
