"""What the pair cache buys training on a generated gesture set: seconds per random draw with and
without it, and the time to build it (into a temporary folder, so the set's own cache is left as it
is). Usage:
    .venv/bin/python bench/pair_cache.py [--data data/miburi_v2_320] [--draws 50]   (writes docs/records/gesture_flow/pair_cache.json)
"""

from __future__ import annotations

import argparse
import datetime as dt
import random
import sys
import tempfile
import time
from pathlib import Path

from studylib.records import write_record

REPO = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", default="data/miburi_v2_320")
    p.add_argument("--split", default="train")
    p.add_argument("--draws", type=int, default=50)
    p.add_argument("--record", default="docs/records/gesture_flow/pair_cache.json")
    a = p.parse_args(argv)

    from miburi.flow.train.export import machine_description
    from miburi.gesture.data.flowpairs import GesturePairs

    plain = GesturePairs(REPO / a.data, a.split)
    draws = random.Random(0).sample(range(len(plain)), min(a.draws, len(plain)))

    def per_draw(ds) -> float:
        t0 = time.perf_counter()
        for i in draws:
            ds[i]
        return (time.perf_counter() - t0) / len(draws)

    uncached = per_draw(plain)
    with tempfile.TemporaryDirectory(dir=REPO / a.data) as tmp:
        cached = GesturePairs(REPO / a.data, a.split)
        t0 = time.perf_counter()
        cached.prepare_random_access(cache_dir=Path(tmp))
        build_s = time.perf_counter() - t0
        size = sum(f.stat().st_size for f in Path(tmp).glob("*.npy"))
        with_cache = per_draw(cached)
        del cached  # unmapped before its folder goes
    record = {"date": dt.date.today().isoformat(), "machine": machine_description(), "dataset": f"gestures:{a.data}:{a.split}",
              "pairs": len(plain), "draws": len(draws), "ms_per_draw": {"decoded": round(1e3 * uncached, 1),
                                                                         "cached": round(1e3 * with_cache, 1)},
              "build_s": round(build_s, 1), "cache_gb": round(size / 1e9, 2)}
    write_record(REPO / a.record, record)
    print(record)
    return 0


if __name__ == "__main__":
    sys.exit(main())
