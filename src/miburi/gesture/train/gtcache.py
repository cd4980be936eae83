"""A flow cache of a generated set's *exact* flow: the upper bound of any flow method.

Training TSN on it (``miburi gesture train --flow cache:DIR``) separates the two reasons a
model can be bad: if exact flow does not reach high training accuracy quickly, the fault is in
the TSN pipeline (input scale, crops, sampling, optimisation), not in the flow method. Fields
are area-resized to the cache size with their values scaled by the same factor, i.e. in pixels
of the cache's resolution, as a flow method run on resized frames would give them.

``python -m miburi.gesture.train.gtcache --dataset miburi:ROOT[:split] --size 160x120 --out DIR``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from miburi.errors import DataError, MiburiError
from miburi.gesture.flowcache import ClipWriter, clip_dir, read_marker

from .data import _gt_fields, _gt_source

METHOD = "gt"


def write_gt_clip(item, out: str | Path, *, size: tuple[int, int], fmt: str = "npy", batch: int = 16) -> dict:
    """One clip's exact flow at `size` (W, H) into the cache; returns its done marker."""
    from miburi.gesture.synth.gt import GroundTruth

    src = _gt_source(item)
    if src is None:
        raise DataError(f"{item.path}: no ground-truth flow (not a generated clip)")
    gt = GroundTruth.of(*src)
    writer = ClipWriter(clip_dir(out, item.clip_id), fmt)
    n = gt.frames - 1
    for i in range(0, n, batch):
        writer.write(_gt_fields(src, np.arange(i, min(n, i + batch)), size))
    return writer.finish({"clip_id": item.clip_id, "video": str(item.path), "label": item.label, "method": METHOD,
                          "size": f"{size[0]}x{size[1]}", "width": int(size[0]), "height": int(size[1]),
                          "frames": gt.frames})


def write_gt_cache(dataset, out: str | Path, *, size: tuple[int, int], fmt: str = "npy",
                   progress: bool = True) -> int:
    """Every clip of `dataset` without a done marker; returns how many were written."""
    todo = [it for it in dataset.items if read_marker(clip_dir(out, it.clip_id)) is None]
    for it in tqdm(todo, unit="clip", desc="gt flow", disable=not progress, dynamic_ncols=True):
        write_gt_clip(it, out, size=size, fmt=fmt)
    return len(todo)


def main(argv: list[str] | None = None) -> int:
    from miburi.gesture.data.spec import parse_gesture_spec
    from miburi.utils.sizes import parse_size

    p = argparse.ArgumentParser(prog="python -m miburi.gesture.train.gtcache", description=__doc__.split("\n\n")[0])
    p.add_argument("--dataset", required=True, help="miburi:ROOT[:train|test|all] of a generated set")
    p.add_argument("--size", required=True, help="flow size WxH")
    p.add_argument("--out", required=True, help="cache folder")
    p.add_argument("--format", choices=("npy", "jpg"), default="npy")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)
    try:
        n = write_gt_cache(parse_gesture_spec(args.dataset), args.out, size=parse_size(args.size),
                           fmt=args.format, progress=not args.quiet)
    except MiburiError as exc:
        print(f"miburi: error: {exc}", file=sys.stderr)
        return 2
    print(f"{args.out}: wrote exact flow of {n} clips")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
