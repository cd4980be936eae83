"""A flow cache of a generated set's *exact* flow: the upper bound of any flow method.

`miburi gesture extract-flow --flow exact` writes it in the layout and marker of any other
method's cache (frames size, pool), so `miburi gesture train --flow cache:DIR` trains on it and
`miburi gesture eval --flow-cache DIR` scores the model on it. Training TSN on it separates the
two reasons a model can be bad: if exact flow does not reach high accuracy, the fault is in the
TSN pipeline (input scale, crops, sampling, optimisation), not in the flow method. The field of
frames at (W, H) pooled by P is the exact flow area-resized to (W/P, H/P) with its values scaled
by the same factor: what a flow method run at (W, H) and pooled by P would ideally give.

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

METHOD = "exact"


def write_gt_clip(item, out: str | Path, *, size: tuple[int, int], pool: int = 1, fmt: str = "npy",
                  batch: int = 16) -> dict:
    """One clip's exact flow for frames of `size` (W, H) pooled by `pool`; returns its marker."""
    from miburi.gesture.synth.gt import GroundTruth

    src = _gt_source(item)
    if src is None:
        raise DataError(f"{item.path}: no ground-truth flow (not a generated clip: exact flow needs ROOT/gt/)")
    field = (int(size[0]) // pool, int(size[1]) // pool)
    if min(field) < 1:
        raise MiburiError(f"--size {size[0]}x{size[1]} pooled by {pool} leaves no pixels")
    gt = GroundTruth.of(*src)
    writer = ClipWriter(clip_dir(out, item.clip_id), fmt)
    n = gt.frames - 1
    for i in range(0, n, batch):
        writer.write(_gt_fields(src, np.arange(i, min(n, i + batch)), field))
    return writer.finish({"clip_id": item.clip_id, "video": str(item.path), "label": item.label, "method": METHOD,
                          "size": f"{size[0]}x{size[1]}", "width": int(size[0]), "height": int(size[1]),
                          "frames": gt.frames, "pool": pool if pool > 1 else None})


def write_gt_cache(dataset, out: str | Path, *, size: tuple[int, int], pool: int = 1, fmt: str = "npy",
                   progress: bool = True, shard: tuple[int, int] | None = None) -> tuple[int, int]:
    """Every clip of `dataset` (of its `shard` K/N) without a done marker; returns (written, done before).
    A cache written at another size or pool is an error, never mixed."""
    items = dataset.items if shard is None else dataset.items[shard[0]::shard[1]]
    want = {"method": METHOD, "size": f"{size[0]}x{size[1]}", "pool": pool if pool > 1 else None}
    todo = []
    for it in items:
        m = read_marker(clip_dir(out, it.clip_id))
        if m is None:
            todo.append(it)
        elif {k: m.get(k) for k in want} != want:
            raise MiburiError(f"{clip_dir(out, it.clip_id)}: already extracted with "
                              f"{ {k: m.get(k) for k in want} }, not {want}; use another --out")
    for it in tqdm(todo, unit="clip", desc="exact flow", disable=not progress, dynamic_ncols=True):
        write_gt_clip(it, out, size=size, pool=pool, fmt=fmt)
    return len(todo), len(items) - len(todo)


def main(argv: list[str] | None = None) -> int:
    from miburi.gesture.data.spec import parse_gesture_spec
    from miburi.utils.sizes import parse_size

    p = argparse.ArgumentParser(prog="python -m miburi.gesture.train.gtcache", description=__doc__.split("\n\n")[0])
    p.add_argument("--dataset", required=True, help="miburi:ROOT[:train|test|all] of a generated set")
    p.add_argument("--size", required=True, help="frame size WxH the flow is for")
    p.add_argument("--pool", type=int, default=1, help="pool the field by N (default 1)")
    p.add_argument("--out", required=True, help="cache folder")
    p.add_argument("--format", choices=("npy", "jpg"), default="npy")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)
    try:
        n, _ = write_gt_cache(parse_gesture_spec(args.dataset), args.out, size=parse_size(args.size), pool=args.pool,
                              fmt=args.format, progress=not args.quiet)
    except MiburiError as exc:
        print(f"miburi: error: {exc}", file=sys.stderr)
        return 2
    print(f"{args.out}: wrote exact flow of {n} clips")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
