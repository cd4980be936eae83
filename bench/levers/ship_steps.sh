#!/bin/bash
# The steps that make a trained TSN folder a complete model as models/gesture was made: copy, fit familiarity (the
# training clips + the 40 pretraining people, threshold from the validation people), record and tune live spotting
# on the validation scenes, evaluate (held-out repetition and unseen people from the videos, the training clips
# from the cache), then print the ship command. Usage: ship_steps.sh SRC NAME CACHE
#   SRC: the trained folder; NAME: runs/ship/NAME and docs/records/spotting/NAME.json; CACHE: the flow cache of the
#   protocol's set (with CACHE_s100 and CACHE_seed2 beside it: docs/datasets.md)
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
SRC=$1 NAME=$2 C=$3
F=runs/ship/$NAME E=runs/ship/eval-$NAME
mkdir -p $E
if [ ! -f $F/card.json ]; then
  rm -rf $F.tmp; mkdir -p $F.tmp; cp $SRC/card.json $SRC/model.safetensors $F.tmp/; mv $F.tmp $F
fi
[ -f $F/familiar.safetensors ] || .venv/bin/miburi gesture familiar --model $F --quiet \
  --fit miburi:data/miburi_v2_320:train --fit-cache $C --fit miburi:data/miburi_v2_320_seed100:all --fit-cache ${C}_s100 \
  --calibrate miburi:data/miburi_v2_320_seed2:all --calibrate-cache ${C}_seed2
[ -f docs/records/spotting/$NAME.json ] || .venv/bin/python bench/spotting_study.py --model $F
.venv/bin/python bench/spotting_study.py --tune $F --write
for s in test:miburi:data/miburi_v2_320:test unseen:miburi:data/miburi_v2_320_seed1:all; do
  [ -f $E/${s%%:*}.json ] || .venv/bin/miburi gesture eval --checkpoint $F --dataset ${s#*:} --json $E/${s%%:*}.json \
    --confusion $E/${s%%:*}.png --quiet
done
[ -f $E/train.json ] || .venv/bin/miburi gesture eval --checkpoint $F --dataset miburi:data/miburi_v2_320:train \
  --flow-cache $C --json $E/train.json --quiet
echo "ready: .venv/bin/python bench/ship_gesture_model.py --model $F --test $E/test.json --unseen $E/unseen.json --train-eval $E/train.json"
