#!/bin/bash
# issue 23 lever: the shipped model (member 1, fine-tuned on dis-medium-s4) fine-tuned again on DIS-medium at a
# sparser patch stride (arg: 5 or 6; stride_time.py times them), 20 epochs at lr 3e-4, then scored on the validation
# (seed 2) and unseen (seed 1) people against the shipped model (McNemar). Resumes. Records in
# docs/records/recognizer/stride/. Then, if it keeps the accuracy (`SHIP=1`): bench/levers/ship_steps.sh with
# this model (familiarity, live spotting, evaluations), as the shipped model was made. Usage: strideft.sh 5
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
ST=${1:?stride, e.g. 5}
C=data/cache_v2/dis-medium-s$ST-320p2 out=runs/lever/s${ST}ft-m1 R=docs/records/recognizer/stride S=docs/records/recognizer/s4ft
mkdir -p $R
.venv/bin/miburi gesture extract-flow --dataset miburi:data/miburi_v2_320:all --flow dis-medium-s$ST --size 320x240 --pool 2 \
  --format npy --out $C --threads 1 --quiet
res=""; [ -d $out/train ] && res="--resume"
[ -f $out/card.json ] || .venv/bin/miburi gesture train --dataset miburi:data/miburi_v2_320:train --flow cache:$C \
    --segments 7 --length 10 --dropout 0.2 --optimizer adam --epochs 20 --lr 3e-4 --init models/gesture \
    --out $out --quiet $res
for s in 2:val:_seed2:m1_val_s25 1:unseen:_seed1:m1_unseen_s25; do
  set -- ${s//:/ }
  .venv/bin/miburi gesture extract-flow --dataset miburi:data/miburi_v2_320_seed$1:all --flow dis-medium-s$ST \
    --size 320x240 --pool 2 --format npy --out $C$3 --threads 1 --quiet
  [ -f $R/s${ST}ft_$2.json ] || .venv/bin/miburi gesture eval --checkpoint $out --dataset miburi:data/miburi_v2_320_seed$1:all \
      --flow-cache $C$3 --json $R/s${ST}ft_$2.json --quiet
  echo "== $2: shipped (A) vs s$ST-fine-tuned (B)"; .venv/bin/miburi gesture compare $S/$4.json $R/s${ST}ft_$2.json || true
done
[ "${SHIP:-0}" = 1 ] || exit 0
.venv/bin/miburi gesture extract-flow --dataset miburi:data/miburi_v2_320_seed100:all --flow dis-medium-s$ST --size 320x240 \
  --pool 2 --format npy --out ${C}_s100 --threads 1 --quiet
exec bench/levers/ship_steps.sh $out s${ST}ft-m1 $C
