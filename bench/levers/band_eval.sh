#!/bin/bash
# issue 23 lever: flow computed only on the columns the centre test crop reads (+16 px each side; the
# default of `gesture eval` without a cache since this lever), the s4-fine-tuned fusion at 25 snippets, from the
# videos, on the validation (seed 2) and unseen (seed 1) people; compared with the whole-frame flow of the caches
# (bench/levers/s4ft_val.sh, s4ft_eval.sh)
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
R=docs/records/recognizer/s4ft
for s in 2:val 1:unseen; do
  .venv/bin/miburi gesture eval --checkpoint runs/lever/fusion-s4ft --dataset miburi:data/miburi_v2_320_seed${s%%:*}:all \
    --snippets 25 --json $R/band_${s##*:}_s25.json --quiet
done
echo "== validation: band vs whole frame"; .venv/bin/miburi gesture compare $R/val_s4ft_s25.json $R/band_val_s25.json || true
echo "== unseen: band vs whole frame"; .venv/bin/miburi gesture compare $R/s4ft_s25.json $R/band_unseen_s25.json || true
echo "== unseen: band vs shipped"; .venv/bin/miburi gesture compare docs/records/recognizer/rgb-k7/shipped_unseen.json $R/band_unseen_s25.json || true
