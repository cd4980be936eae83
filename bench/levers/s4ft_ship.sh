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
exec bench/levers/ship_steps.sh runs/lever/s4ft-m1 s4ft-m1 data/cache_v2/dis-medium-s4-320p2
