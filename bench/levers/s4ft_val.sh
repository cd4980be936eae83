#!/bin/bash
# issue 23 lever, the choice on the validation people (generator seed 2, docs/datasets.md), not on the unseen:
# the shipped fusion (DIS-medium, 25 snippets) against the s4-fine-tuned fusion (bench/levers/s4ft_eval.sh builds
# runs/lever/fusion-s4ft) at 25, 15, 10 and 7 snippets. Needs the seed-2 caches:
#   miburi gesture extract-flow --dataset miburi:data/miburi_v2_320_seed2:all --flow dis-medium --size 320x240 \
#       --pool 2 --format npy --out data/cache_v2/dism320p2_seed2      (and dis-medium-s4 -> dis-medium-s4-320p2_seed2)
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
R=docs/records/recognizer/s4ft
D=miburi:data/miburi_v2_320_seed2:all
.venv/bin/miburi gesture eval --checkpoint models/gesture --dataset $D --flow-cache data/cache_v2/dism320p2_seed2 \
  --json $R/val_shipped.json --quiet
for n in 25 15 10 7; do
  .venv/bin/miburi gesture eval --checkpoint runs/lever/fusion-s4ft --dataset $D \
    --flow-cache data/cache_v2/dis-medium-s4-320p2_seed2 --snippets $n --json $R/val_s4ft_s$n.json --quiet
done
for n in 25 15 10 7; do
  echo "== validation: s4ft at $n snippets vs shipped"; .venv/bin/miburi gesture compare $R/val_shipped.json $R/val_s4ft_s$n.json || true
done
