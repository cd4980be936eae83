#!/bin/bash
# issue 23: the s4-fine-tuned member 1 alone at 25 snippets with crop-column flow (the recognizer's default),
# from the videos, on the validation (seed 2) and unseen (seed 1) people, against the shipped fusion
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
R=docs/records/recognizer/s4ft
for s in 2:val 1:unseen; do
  .venv/bin/miburi gesture eval --checkpoint runs/lever/s4ft-m1 --dataset miburi:data/miburi_v2_320_seed${s%%:*}:all \
    --snippets 25 --json $R/m1_band_${s##*:}_s25.json --quiet
done
echo "== validation: member 1, crop columns vs shipped"; .venv/bin/miburi gesture compare $R/val_shipped.json $R/m1_band_val_s25.json || true
echo "== validation: member 1, crop columns vs whole frame"; .venv/bin/miburi gesture compare $R/m1_val_s25.json $R/m1_band_val_s25.json || true
echo "== unseen: member 1, crop columns vs shipped"; .venv/bin/miburi gesture compare docs/records/recognizer/rgb-k7/shipped_unseen.json $R/m1_band_unseen_s25.json || true
echo "== unseen: member 1, crop columns vs whole frame"; .venv/bin/miburi gesture compare $R/m1_unseen_s25.json $R/m1_band_unseen_s25.json || true
