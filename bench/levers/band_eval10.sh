#!/bin/bash
# issue 23 lever: as band_eval.sh, at 10 snippets (the s4-fine-tuned fusion; crop columns, from the videos)
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
R=docs/records/recognizer/s4ft
for s in 2:val 1:unseen; do
  .venv/bin/miburi gesture eval --checkpoint runs/lever/fusion-s4ft --dataset miburi:data/miburi_v2_320_seed${s%%:*}:all \
    --snippets 10 --json $R/band_${s##*:}_s10.json --quiet
done
echo "== validation: band vs whole frame, 10 snippets"; .venv/bin/miburi gesture compare $R/val_s4ft_s10.json $R/band_val_s10.json || true
echo "== validation: band 10 snippets vs shipped"; .venv/bin/miburi gesture compare $R/val_shipped.json $R/band_val_s10.json || true
echo "== unseen: band vs whole frame, 10 snippets"; .venv/bin/miburi gesture compare $R/s4ft_s10.json $R/band_unseen_s10.json || true
echo "== unseen: band 10 snippets vs shipped"; .venv/bin/miburi gesture compare docs/records/recognizer/rgb-k7/shipped_unseen.json $R/band_unseen_s10.json || true
