"""Seconds per 640x480 4 s clip of the shipped model (models/gesture) against the fusion it was
taken from (models/gesture_fusion), each as `miburi gesture eval` opens it (25 snippets, flow on
the columns the centre crop reads), timed alternately in one run on the bench's clip (2 torch
threads, as `miburi bench`), so the ratio holds however fast the host runs that hour. Usage:
    .venv/bin/python bench/levers/ship_time.py [--repeats 7] [--out docs/records/recognizer/s4ft/timing_shipped.json]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from s4ft_time import alternate

REPO = Path(__file__).resolve().parents[2]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--out", default="docs/records/recognizer/s4ft/timing_shipped.json")
    a = p.parse_args(argv)
    from miburi.gesture.tsn.opening import open_recognizer
    from miburi.perf.recognition import bench_clip

    setups = {f"models/{n}": open_recognizer(REPO / "models" / n) for n in ("gesture", "gesture_fusion")}
    alternate(setups, bench_clip(), a.repeats, REPO / a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
