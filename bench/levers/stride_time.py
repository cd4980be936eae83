"""Seconds per 640x480 4 s clip of the shipped model (models/gesture: dis-medium-s4, 25 snippets) against
the same weights at 15 snippets and reading DIS-medium at patch stride 5 and 6 (the copies that
stride_eval.sh makes, runs/lever/m1-s5 and m1-s6: the flow's cost does not depend on the weights), each as
`miburi gesture eval` opens it, timed alternately in one run on the bench's clip (2 torch threads). Usage:
    .venv/bin/python bench/levers/stride_time.py [--repeats 7] [--out docs/records/recognizer/stride/timing.json]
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
    p.add_argument("--out", default="docs/records/recognizer/stride/timing.json")
    a = p.parse_args(argv)
    from miburi.gesture.tsn.opening import open_recognizer
    from miburi.perf.recognition import bench_clip

    shipped = REPO / "models" / "gesture"
    setups = {"shipped, dis-medium-s4, 25 snippets": open_recognizer(shipped, snippets=25),
              "shipped, dis-medium-s4, 15 snippets": open_recognizer(shipped, snippets=15)}
    for stride in (5, 6):
        copy = REPO / "runs" / "lever" / f"m1-s{stride}"
        if not (copy / "card.json").exists():
            raise SystemExit(f"{copy}: missing; bench/levers/stride_eval.sh {stride} makes it")
        setups[f"dis-medium-s{stride}, 25 snippets"] = open_recognizer(copy, snippets=25)
    alternate(setups, bench_clip(), a.repeats, REPO / a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
