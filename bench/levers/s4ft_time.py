"""Seconds per 640x480 4 s clip of the shipped model (25 snippets) and of the s4-fine-tuned fusion
(runs/lever/fusion-s4ft, from s4ft_eval.sh) at 25 and 10 snippets and of its member 1 alone at 25
and 15, each with flow over the whole
frame and over the columns the centre crop reads (the recognizer's default since session 16),
timed alternately in one run on the bench's clip (2 torch threads, as `miburi bench`). "shipped" is
the session-12 fusion, models/gesture when the records in docs/records/recognizer/s4ft/ were made,
models/gesture_fusion since member 1 alone replaced it in session 17 (ship_time.py times the two). Usage:
    .venv/bin/python bench/levers/s4ft_time.py [--repeats 5] [--out docs/records/recognizer/s4ft/timing_columns.json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--out", default="docs/records/recognizer/s4ft/timing_columns.json")
    a = p.parse_args(argv)
    from miburi.gesture.tsn.opening import open_recognizer
    from miburi.perf.recognition import bench_clip

    clip = bench_clip()
    shipped, s4ft = REPO / "models" / "gesture_fusion", REPO / "runs" / "lever" / "fusion-s4ft"
    setups = {}
    for where, kw in (("whole frame", {"flow_margin": None}), ("crop columns", {})):
        setups[f"shipped, dis-medium, 25 snippets, {where}"] = open_recognizer(shipped, snippets=25, **kw)
        setups[f"s4ft, dis-medium-s4, 25 snippets, {where}"] = open_recognizer(s4ft, snippets=25, **kw)
        setups[f"s4ft, dis-medium-s4, 10 snippets, {where}"] = open_recognizer(s4ft, snippets=10, **kw)
        for n in (25, 15):  # one member alone: half the TSN's time
            setups[f"s4ft member 1, dis-medium-s4, {n} snippets, {where}"] = open_recognizer(
                REPO / "runs" / "lever" / "s4ft-m1", snippets=n, **kw)
    alternate(setups, clip, a.repeats, REPO / a.out)
    return 0


def alternate(setups: dict, clip, repeats: int, out: Path) -> dict:
    """Each recognizer timed on `clip` in turn, `repeats` rounds (medians written to `out`): the
    setups share every hour of the host's speed, so their ratios hold."""
    from miburi.flow.train.export import machine_description
    from miburi.utils.atomic import atomic_write_text

    times = {k: [] for k in setups}
    for rec in setups.values():
        rec.predict(clip)  # warm-up
    for _ in range(repeats):
        for k, rec in setups.items():
            rec.predict(clip)
            times[k].append(rec.last_timing)
    res = {"clip": f"{clip.shape[2]}x{clip.shape[1]}, {clip.shape[0]} frames", "machine": machine_description(),
           "repeats": repeats, "setups": {k: {f: round(statistics.median(t[f] for t in v), 4)
                                              for f in ("total", "resize", "flow", "tsn")} for k, v in times.items()}}
    atomic_write_text(out, json.dumps(res, indent=1) + "\n")
    for k, v in res["setups"].items():
        print(f"{k}: {v['total']:.3f} s (flow {v['flow']:.3f}, TSN {v['tsn']:.3f}, resize {v['resize']:.3f})")
    return res


if __name__ == "__main__":
    sys.exit(main())
