"""Seconds per 640x480 4 s clip of one model (default models/gesture) with the miburi that Python
imports, for comparing two versions of the code alternately in separate processes, e.g.
    git worktree add /tmp/old <commit>
    for i in 1 2 3; do PYTHONPATH=/tmp/old/src .venv/bin/python bench/levers/clip_time.py; .venv/bin/python bench/levers/clip_time.py; done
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
    p.add_argument("--model", default=str(REPO / "models" / "gesture"))
    p.add_argument("--repeats", type=int, default=5)
    a = p.parse_args(argv)
    import miburi
    from miburi.gesture.tsn.opening import open_recognizer
    from miburi.perf.recognition import bench_clip

    rec, clip = open_recognizer(Path(a.model)), bench_clip()
    rec.predict(clip)  # warm-up
    times = []
    for _ in range(a.repeats):
        rec.predict(clip)
        times.append(rec.last_timing)
    med = {f: round(statistics.median(t[f] for t in times), 4) for f in ("total", "resize", "flow", "tsn")}
    print(json.dumps({"miburi": str(Path(miburi.__file__).parents[1]), **med}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
