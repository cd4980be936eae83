#!/bin/bash
# issue 23 lever: flow computed only on the columns the centre test crop reads (+16 px each side: the default of
# `gesture eval` from videos), from the videos, on the validation (seed 2) and unseen (seed 1) people; each run
# compared with the same model on whole-frame flow (the caches' evaluations: s4ft_val.sh, s4ft_eval.sh,
# s4ft_members.sh) and with the shipped fusion. Runs (all by default): fusion25, fusion10, m1.
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
R=docs/records/recognizer/s4ft
compare() { echo "== $1"; .venv/bin/miburi gesture compare "$2" "$3" || true; }
run() {  # name model snippets prefix whole-frame-val whole-frame-unseen
  local name=$1 model=$2 n=$3 out=$4
  for s in 2:val 1:unseen; do
    .venv/bin/miburi gesture eval --checkpoint $model --dataset miburi:data/miburi_v2_320_seed${s%%:*}:all \
      --snippets $n --json $R/${out}_${s##*:}_s$n.json --quiet
  done
  compare "$name, validation: crop columns vs whole frame" $R/$5.json $R/${out}_val_s$n.json
  compare "$name, validation: crop columns vs shipped" $R/val_shipped.json $R/${out}_val_s$n.json
  compare "$name, unseen: crop columns vs whole frame" $R/$6.json $R/${out}_unseen_s$n.json
  compare "$name, unseen: crop columns vs shipped" docs/records/recognizer/rgb-k7/shipped_unseen.json $R/${out}_unseen_s$n.json
}
for r in ${@:-fusion25 fusion10 m1}; do
  case $r in
    fusion25) run "s4ft fusion, 25 snippets" runs/lever/fusion-s4ft 25 band val_s4ft_s25 s4ft_s25 ;;
    fusion10) run "s4ft fusion, 10 snippets" runs/lever/fusion-s4ft 10 band val_s4ft_s10 s4ft_s10 ;;
    m1) run "s4ft member 1, 25 snippets" runs/lever/s4ft-m1 25 m1_band m1_val_s25 m1_unseen_s25 ;;
    *) echo "unknown run $r (fusion25, fusion10, m1)" >&2; exit 2 ;;
  esac
done
