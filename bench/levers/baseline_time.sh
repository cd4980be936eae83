#!/usr/bin/env bash
# Issue 23's clip time against its own baseline: the code and shipped model of 168f7f8^ (the tree the
# issue measured, 2026-12-18: 0.797 s; its bench timed the fusion's first member) and this tree's
# shipped model, alternately in separate processes on the bench's 640x480 4 s clip (2 torch threads).
# Pause every other job first. Writes docs/records/recognizer/baseline_time.jsonl (one line a run).
#   bench/levers/baseline_time.sh [ROUNDS=5]
set -euo pipefail
cd "$(dirname "$0")/../.."
rounds=${1:-5}
base=/tmp/miburi-issue23-base
[ -d "$base/src" ] || git worktree add -f "$base" 168f7f8^ >/dev/null
out=docs/records/recognizer/baseline_time.jsonl
mkdir -p "$(dirname "$out")"
tmp=$(mktemp)
stamp="$(date -u +%FT%TZ) $(.venv/bin/python -c 'from miburi.flow.train.export import cpu_name; print(cpu_name())' 2>/dev/null || echo unknown CPU)"
for i in $(seq "$rounds"); do
  PYTHONPATH="$base/src" .venv/bin/python bench/levers/clip_time.py --model "$base/models/gesture/members/0" \
      --label "baseline 168f7f8^ (issue 23's tree), its fusion's member 0" | tail -1 >> "$tmp"
  .venv/bin/python bench/levers/clip_time.py --label "this tree, models/gesture" | tail -1 >> "$tmp"
done
.venv/bin/python - "$tmp" "$out" "$stamp" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
base = [r["total"] for r in rows if r["label"].startswith("baseline")]
now = [r["total"] for r in rows if not r["label"].startswith("baseline")]
ratios = [n / b for b, n in zip(base, now)]
summary = {"when": sys.argv[3], "rounds": len(base), "baseline_s": base, "now_s": now,
           "ratio_median": round(statistics.median(ratios), 3), "ratio_range": [round(min(ratios), 3), round(max(ratios), 3)],
           "runs": rows}
with open(sys.argv[2], "a") as f:
    f.write(json.dumps(summary) + "\n")
print(json.dumps({k: v for k, v in summary.items() if k != "runs"}))
PY
rm -f "$tmp"
