#!/bin/bash
# issue 23 lever: the shipped fusion with both members fine-tuned on dis-medium-s4 flow, on the unseen people
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
F=runs/lever/fusion-s4ft
rm -rf $F; mkdir -p $F/members
cp models/gesture/card.json models/gesture/familiar.safetensors $F/
for m in 0 1; do mkdir -p $F/members/$m; cp runs/lever/s4ft-m$m/card.json runs/lever/s4ft-m$m/model.safetensors $F/members/$m/; done
python3 - <<'PY'
import json
p = "runs/lever/fusion-s4ft/card.json"; d = json.load(open(p))
d["sources"] = ["runs/lever/s4ft-m0", "runs/lever/s4ft-m1"]
json.dump(d, open(p, "w"), indent=1)
PY
for n in 25 10 7; do
  .venv/bin/miburi gesture eval --checkpoint $F --dataset miburi:data/miburi_v2_320_seed1:all \
    --flow-cache data/cache_v2/dis-medium-s4-320p2_seed1 --snippets $n --json runs/lever/s4ft_s$n.json --quiet
done
for n in 25 10 7; do
  echo "== s4ft at $n snippets vs shipped at 25"; .venv/bin/miburi gesture compare docs/records/recognizer/rgb-k7/shipped_unseen.json runs/lever/s4ft_s$n.json || true
done
