#!/bin/bash
# issue 23 lever: the shipped members fine-tuned on dis-medium-s4 flow (40 epochs, lr 3e-4, the member-1 recipe)
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
for m in 0 1; do
  out=runs/lever/s4ft-m$m
  [ -f $out/card.json ] && continue
  res=""; [ -d $out/train ] && res="--resume"
  .venv/bin/miburi gesture train --dataset miburi:data/miburi_v2_320:train --flow cache:data/cache_v2/dis-medium-s4-320p2 \
    --segments 7 --length 10 --dropout 0.2 --optimizer adam --epochs 40 --lr 3e-4 --init models/gesture_fusion/members/$m \
    --out $out --quiet $res
done
echo done
