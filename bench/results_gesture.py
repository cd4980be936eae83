"""Table IV at CPU scale: TSN over each flow method and the iDT baseline on the generated MIBURI
set (paper's split: reps 1-3 train, rep 4 tests), plus a second set of unseen people; writes
docs/results.md's gesture section, docs/results_gesture.{md,csv} and docs/img/gesture_speed_accuracy.png.

The parts live in bench/table4/ (catalog of rows, run, records, timing, quality, findings, report).
Every stage resumes (flow caches skip finished clips, TSN runs continue their checkpoint,
evaluations are cached), so an interrupted run picks up where it stopped. Rows whose inputs are
missing (e.g. a flow network not trained yet) are listed as not run, never invented. Usage:
    nice -n 10 .venv/bin/python bench/results_gesture.py [--rows dis-medium,flownets,...] [--threads 1] [--workers 2]
    .venv/bin/python bench/results_gesture.py --retime 6 --threads 1   # every finished row's timing, one sitting
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from table4.catalog import DEFAULT_ROWS, LABEL, REPO
from table4.quality import flow_quality, zero_flow_quality
from table4.records import add_to_record, load_row, save_row, with_recorded_rows
from table4.report import write_docs
from table4.run import idt_row, tsn_row
from table4.timing import reevaluate, retime


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", default="data/miburi_v2_320", help="generated MIBURI set (train/test by repetition)")
    p.add_argument("--unseen", default="data/miburi_v2_320_seed1", help="a set of other people (another --seed)")
    p.add_argument("--runs", default="runs/results_gesture")
    p.add_argument("--records", default="docs/records/gesture",
                   help="finished rows, tracked in git: a row measured in one session survives the next (runs/ may not)")
    p.add_argument("--rerun", default="", help="comma-separated rows to measure again although a record exists")
    p.add_argument("--reevaluate", default="", metavar="ROWS",
                   help="comma-separated finished TSN rows to evaluate again with their model here (new accuracy, "
                        "timing and per-clip results in the record; it keeps the accuracies it replaced)")
    p.add_argument("--docs", default="docs")
    p.add_argument("--rows", default=",".join(DEFAULT_ROWS))
    p.add_argument("--flow-runs", default="runs/flow_long", help="flow study checkpoints: DIR/<net>/model.safetensors")
    p.add_argument("--flow-kept", default="models/flow/study",
                   help="the study's weights kept in git (DIR/<net>.safetensors), used where --flow-runs has none")
    p.add_argument("--size", default="320x240", help="frame size the flow is computed at")
    p.add_argument("--pool", type=int, default=2, help="flow field pooled by this before the TSN")
    p.add_argument("--tvl1-size", default="160x120", help="TV-L1's frame size (it costs ~0.4 s per 160x120 pair here)")
    p.add_argument("--tvl1", default="tvl1-fast", choices=["tvl1", "tvl1-fast"],
                   help="the TV-L1 row's solver: tvl1-fast (stopping tolerance 0.03, 3.8x faster: the row fits one "
                        "session) or tvl1 (OpenCV's defaults: ~11 h of one core for the row (792 clips of 110 pairs))")
    p.add_argument("--epochs", type=float, default=80)
    p.add_argument("--e2e-epochs", type=float, default=5,
                   help="end-to-end fine-tuning of a fixed-flow row's model (5: what the table's rows ran, ~1 h each here)")
    p.add_argument("--bni-epochs", type=float, default=40,
                   help="epochs of a BN-Inception row (40: what the table's row ran, ~1 h here; --epochs' 80 is ~2 h)")
    p.add_argument("--ft-steps", type=int, default=2000, help="steps of a -ft row's flow fine-tuning on gestures:")
    p.add_argument("--ft-lr", type=float, default=1e-4, help="its learning rate (halved at 1/2, 2/3, 5/6)")
    p.add_argument("--idt-size", default="160x120")
    p.add_argument("--idt-gmm", type=int, default=64)
    p.add_argument("--threads", type=int, help="torch threads for every stage (default: all cores)")
    p.add_argument("--workers", type=int, default=1,
                   help="processes side by side: flow extraction in shards, the two evaluations at once "
                        "(with --threads 1, one per core)")
    p.add_argument("--no-flow-epe", dest="flow_epe", action="store_false",
                   help="skip each row's flow EPE on the unseen clips (TV-L1's takes ~30 min here)")
    p.add_argument("--retime", type=int, default=0, metavar="K",
                   help="only time the finished rows again (builds nothing), one after another, on every K-th unseen "
                        "video (6: 22 videos, two per class): rows timed in their own runs met different loads; rows "
                        "without a model here keep their own timing")
    p.add_argument("--report-only", action="store_true", help="only rewrite the docs from cached results")
    return p.parse_args(argv)


def main(argv=None) -> int:
    a = parse_args(argv)
    if a.workers < 1:
        raise SystemExit(f"--workers must be >= 1, got {a.workers}")
    if a.threads:  # inherited by every stage's process (torch, OpenCV and OpenMP read it)
        os.environ["OMP_NUM_THREADS"] = str(a.threads)
    runs = REPO / a.runs
    t0 = time.time()
    rows, missing = [], []
    records, rerun = REPO / a.records, {r for r in a.rerun.split(",") if r}
    again = {r for r in a.reevaluate.split(",") if r}
    for row in [r for r in a.rows.split(",") if r]:
        if row not in LABEL:
            raise SystemExit(f"unknown row {row!r}; known: {', '.join(LABEL)}")
        result = load_row(row, records, runs, use_cache=row not in rerun)
        if result is not None and row in again and not a.report_only:
            result = reevaluate(result, a, runs, records)
        if result is None and not a.report_only and not a.retime:
            result = idt_row(a, runs) if row == "idt" else tsn_row(row, a, runs)
            if result is not None:
                result = save_row(result, a, records)
        if result is not None and "flow_epe" not in result and not a.report_only and not a.retime and a.flow_epe:
            if (fq := flow_quality(row, a, runs)) is not None:
                result = {**result, "flow_epe": fq}
                add_to_record(result, records)
        (rows if result is not None else missing).append(result if result is not None else row)
        print(f"{row}: {'done' if result else 'not run (inputs missing)'}", flush=True)
    rows, missing = with_recorded_rows(rows, missing, a, records, runs)
    if a.retime and not a.report_only:
        rows = retime(rows, a, runs, records)
    write_docs(rows, missing, a, time.time() - t0, zero_flow_quality(a, runs, records))
    return 0


if __name__ == "__main__":
    sys.exit(main())
