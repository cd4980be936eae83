#!/bin/bash
# issue 23 lever: DIS-medium's patch search at a sparser patch stride (5 or 6 px, the shipped flow's 4; no
# variational refinement as `dis-medium-s4`), read by the shipped model unchanged: caches of the validation
# (seed 2) and unseen (seed 1) people, models/gesture scored on them (a copy whose card names the stride's flow)
# and compared with the shipped flow (McNemar). Records in docs/records/recognizer/stride/. Args: strides (5 6).
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
R=docs/records/recognizer/stride S=docs/records/recognizer/s4ft
mkdir -p $R
for st in ${@:-5 6}; do
  m=runs/lever/m1-s$st
  if [ ! -f $m/card.json ]; then  # the shipped weights, the card's flow renamed
    mkdir -p $m; cp models/gesture/model.safetensors models/gesture/familiar.safetensors $m/
    .venv/bin/python -c "import json,sys; c=json.load(open('models/gesture/card.json')); c['flow'].update(method=sys.argv[1], source='cache:data/cache_v2/'+sys.argv[1]+'-320p2'); json.dump(c, open('$m/card.json', 'w'), indent=1)" dis-medium-s$st
  fi
  for s in 2:val:_seed2:m1_val_s25 1:unseen:_seed1:m1_unseen_s25; do
    set -- ${s//:/ }
    C=data/cache_v2/dis-medium-s$st-320p2$3
    .venv/bin/miburi gesture extract-flow --dataset miburi:data/miburi_v2_320_seed$1:all --flow dis-medium-s$st \
      --size 320x240 --pool 2 --format npy --out $C --threads 1 --quiet
    [ -f $R/m1_s${st}_$2.json ] || .venv/bin/miburi gesture eval --checkpoint $m --dataset miburi:data/miburi_v2_320_seed$1:all \
      --flow-cache $C --json $R/m1_s${st}_$2.json --quiet
    echo "== stride $st, $2: shipped flow (A) vs stride $st (B)"; .venv/bin/miburi gesture compare $S/$4.json $R/m1_s${st}_$2.json || true
  done
done
