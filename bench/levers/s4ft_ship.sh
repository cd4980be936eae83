#!/bin/bash
# issue 23: ship the s4-fine-tuned fusion (bench/levers/s4ft.sh trains its members) as models/gesture:
# fuse, fit familiarity (as the shipped model's: training clips + the 40 pretraining people, threshold from the
# validation people), tune live spotting on the validation scenes, evaluate, write the card. Needs the
# dis-medium-s4 caches of seeds 0, 2 and 100 (docs/datasets.md):
#   miburi gesture extract-flow --dataset miburi:data/miburi_v2_320_seed100:all --flow dis-medium-s4 --size 320x240 \
#       --pool 2 --format npy --out data/cache_v2/dis-medium-s4-320p2_s100
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
F=runs/ship/fusion-s4ft E=runs/ship/eval-s4ft C=data/cache_v2/dis-medium-s4-320p2
mkdir -p $E
[ -f $F/card.json ] || .venv/bin/miburi gesture fuse --members runs/lever/s4ft-m0,runs/lever/s4ft-m1 --out $F
[ -f $F/familiar.safetensors ] || .venv/bin/miburi gesture familiar --model $F --quiet \
  --fit miburi:data/miburi_v2_320:train --fit-cache $C --fit miburi:data/miburi_v2_320_seed100:all --fit-cache ${C}_s100 \
  --calibrate miburi:data/miburi_v2_320_seed2:all --calibrate-cache ${C}_seed2
[ -f docs/records/spotting/fusion-s4ft.json ] || .venv/bin/python bench/spotting_study.py --model $F
.venv/bin/python bench/spotting_study.py --tune $F --write
for s in test:miburi:data/miburi_v2_320:test unseen:miburi:data/miburi_v2_320_seed1:all; do
  .venv/bin/miburi gesture eval --checkpoint $F --dataset ${s#*:} --json $E/${s%%:*}.json --confusion $E/${s%%:*}.png --quiet
done
.venv/bin/miburi gesture eval --checkpoint $F --dataset miburi:data/miburi_v2_320:train --flow-cache $C --json $E/train.json --quiet
