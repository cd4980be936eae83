"""Seconds per 640x480 4 s clip of one model (default models/gesture) with the miburi that Python
imports, for comparing two versions of the code alternately in separate processes, e.g.
    git worktree add /tmp/old <commit>
    for i in 1 2 3; do PYTHONPATH=/tmp/old/src .venv/bin/python bench/levers/clip_time.py; .venv/bin/python bench/levers/clip_time.py; done
Runs on code from before `miburi.perf` existed too (issue 23's baseline, bench/levers/baseline_time.sh).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _open(model: Path):
    try:
        from miburi.gesture.tsn.opening import open_recognizer
    except ImportError:  # older trees: one TSN folder (a fusion's member)
        from miburi.gesture.tsn.recognizer import Recognizer

        return Recognizer.from_dir(model)
    return open_recognizer(model)


def _clip():
    try:
        from miburi.perf.recognition import bench_clip
    except ImportError:
        from miburi.bench.recognition import bench_clip
    return bench_clip()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default=str(REPO / "models" / "gesture"))
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--label", help="a name for this setup in the output line")
    a = p.parse_args(argv)
    import miburi

    rec, clip = _open(Path(a.model)), _clip()
    rec.predict(clip)  # warm-up
    times = []
    for _ in range(a.repeats):
        rec.predict(clip)
        times.append(rec.last_timing)
    med = {f: round(statistics.median(t[f] for t in times), 4) for f in ("total", "resize", "flow", "tsn")}
    print(json.dumps({"label": a.label, "miburi": str(Path(miburi.__file__).parents[1]), "model": a.model,
                      "repeats": a.repeats, **med}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
