#!/bin/bash
# issue 23: ship the s4-fine-tuned member 1 (bench/levers/s4ft.sh trains it; chosen on the validation people by
# bench/levers/s4ft_members.sh and columns_eval.sh m1) as models/gesture: copy, fit familiarity as the shipped model's was
# (training clips + the 40 pretraining people, threshold from the validation people), tune live spotting on the
# validation scenes, evaluate, write the card. Needs the dis-medium-s4 caches of seeds 0, 2 and 100
# (docs/datasets.md), e.g.
#   miburi gesture extract-flow --dataset miburi:data/miburi_v2_320_seed100:all --flow dis-medium-s4 --size 320x240 \
#       --pool 2 --format npy --out data/cache_v2/dis-medium-s4-320p2_s100
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
F=runs/ship/s4ft-m1 E=runs/ship/eval-s4ft-m1 C=data/cache_v2/dis-medium-s4-320p2
mkdir -p $E
if [ ! -f $F/card.json ]; then
  rm -rf $F.tmp; mkdir -p $F.tmp; cp runs/lever/s4ft-m1/card.json runs/lever/s4ft-m1/model.safetensors $F.tmp/; mv $F.tmp $F
fi
[ -f $F/familiar.safetensors ] || .venv/bin/miburi gesture familiar --model $F --quiet \
  --fit miburi:data/miburi_v2_320:train --fit-cache $C --fit miburi:data/miburi_v2_320_seed100:all --fit-cache ${C}_s100 \
  --calibrate miburi:data/miburi_v2_320_seed2:all --calibrate-cache ${C}_seed2
[ -f docs/records/spotting/s4ft-m1.json ] || .venv/bin/python bench/spotting_study.py --model $F
.venv/bin/python bench/spotting_study.py --tune $F --write
for s in test:miburi:data/miburi_v2_320:test unseen:miburi:data/miburi_v2_320_seed1:all; do
  [ -f $E/${s%%:*}.json ] || .venv/bin/miburi gesture eval --checkpoint $F --dataset ${s#*:} --json $E/${s%%:*}.json \
    --confusion $E/${s%%:*}.png --quiet
done
[ -f $E/train.json ] || .venv/bin/miburi gesture eval --checkpoint $F --dataset miburi:data/miburi_v2_320:train \
  --flow-cache $C --json $E/train.json --quiet
echo "ready: .venv/bin/python bench/ship_gesture_model.py --model $F --test $E/test.json --unseen $E/unseen.json --train-eval $E/train.json"
