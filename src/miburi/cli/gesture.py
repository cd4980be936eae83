"""`miburi gesture extract-flow`: videos -> TSN flow cache (TSN commands live in other files)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from miburi.cli.args import check_device, int_at_least
from miburi.cli.flow import parse_size, positive_float
from miburi.errors import MiburiError
from miburi.utils.cores import usable_cores
from miburi.utils.outputs import check_out_dir

# kept here (not imported from gesture.data.spec) so building the parser does not load cv2
SPEC_HELP = ("miburi:ROOT[:train|test|all], isogd:ROOT:train|valid|test, ucf:ROOT:train|test|LISTFILE, "
             "folder:ROOT; join several with '+'")


def register(sub) -> None:
    p = sub.add_parser("extract-flow", help="compute optical flow of every video into a TSN flow cache",
                       description="Writes DIR/<clip_id>/flow_x_00001.jpg ... (or flow.npy) and a .done "
                                   "marker per clip; a rerun skips finished clips.")
    p.add_argument("--dataset", required=True, help=SPEC_HELP)
    p.add_argument("--flow", required=True, metavar="METHOD", help="flow network (see `miburi flow models`), "
                   "classical method (tvl1, farneback, dis-fast, ...), or exact (a generated set's ground truth: "
                   "the ceiling of any method)")
    p.add_argument("--weights", help="safetensors weights for a network")
    p.add_argument("--width", type=positive_float, help="network channel width (default: from the weights' card)")
    p.add_argument("--size", default="340x256", help="frame size WxH the flow is computed at (default 340x256, TSN's)")
    p.add_argument("--pool", type=int, default=1, metavar="N",
                   help="average-pool the flow field by N after computing it at --size (default 1)")
    p.add_argument("--out", required=True, help="cache folder")
    p.add_argument("--format", choices=("jpg", "npy"), default="jpg",
                   help="jpg: TSN's 8-bit images (±20 px); npy: float16 arrays (default jpg)")
    p.add_argument("--batch", type=int, default=8, help="frame pairs per forward pass (default 8)")
    p.add_argument("--limit", type=int, help="only the first N videos")
    p.add_argument("--shard", type=parse_shard, metavar="K/N",
                   help="only every N-th video from the K-th (0-based): run N of these side by side, "
                        "one per core or machine, into the same --out")
    p.add_argument("--threads", type=int_at_least(1), metavar="N",
                   help="torch and OpenCV threads (default: all cores, shared among --shard's N processes)")
    p.add_argument("--device", default="cpu", help="torch device, e.g. cpu or cuda (default cpu)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_extract_flow)


def parse_shard(text: str) -> tuple[int, int]:
    """'K/N' -> (K, N), as argparse's type so a bad value is a usage error, not a traceback."""
    import argparse

    k, sep, n = text.partition("/")
    try:
        shard = (int(k), int(n))
    except ValueError:
        shard = None
    if not sep or shard is None or shard[1] < 1 or not 0 <= shard[0] < shard[1]:
        raise argparse.ArgumentTypeError(f"expected K/N with 0 <= K < N (e.g. 0/2), got {text!r}")
    return shard


def cmd_extract_flow(args) -> int:
    from miburi.gesture.data.spec import parse_gesture_spec
    from miburi.gesture.extract import LOG, extract_dataset
    from miburi.gesture.tsn.rgb import RGB, load_input

    check_out_dir(args.out)
    check_device(args.device)
    size = parse_size(args.size)
    if args.batch < 1:
        raise MiburiError(f"--batch must be >= 1, got {args.batch}")
    if args.limit is not None and args.limit < 1:
        raise MiburiError(f"--limit must be >= 1, got {args.limit}")
    threads = args.threads or (max(1, usable_cores() // args.shard[1]) if args.shard else None)
    if threads:  # OpenCV ignores OMP_NUM_THREADS: N shards each on all cores would thrash
        import cv2
        import torch

        torch.set_num_threads(threads)
        cv2.setNumThreads(threads)
    dataset = parse_gesture_spec(args.dataset).head(args.limit)
    if args.flow.lower() == "exact":
        return _extract_exact(args, dataset, size)
    if args.flow.lower() == RGB and args.format != "npy":
        raise MiburiError("--flow rgb caches frames, which only --format npy holds (the JPEG format is TSN's flow)")
    method = load_input(args.flow, weights=args.weights, width=args.width, pool=args.pool)
    name = getattr(method, "model_name", None) or args.flow.lower()
    # what makes two caches differ beyond the method's name: resuming must not mix them
    tags = {"net_width": getattr(method, "width", None), "weights": Path(args.weights).name if args.weights else None}
    tags["pool"] = args.pool if args.pool > 1 else None  # None = 1, as caches from before --pool read
    t0 = time.perf_counter()
    s = extract_dataset(dataset, method, args.out, method_name=name, size=size, fmt=args.format,
                        batch=args.batch, device=args.device, tags=tags, progress=not args.quiet,
                        shard=args.shard)
    wall = time.perf_counter() - t0
    per = [m["seconds"] for m in s.done]
    mean = f", {sum(per) / len(per):.2f} s/video (decode + flow)" if per else ""
    of = f"{len(dataset)} videos"
    if args.shard is not None:  # the shard's videos are those the summary counted
        of = f"{len(s.done) + s.skipped + len(s.failed)} videos (shard {args.shard[0]}/{args.shard[1]} of {len(dataset)})"
    print(f"extracted {len(s.done)}, already done {s.skipped}, failed {len(s.failed)} of {of} "
          f"in {wall:.1f} s{mean}; log: {args.out}/{LOG}")
    for path, reason in s.failed:
        print(f"  failed: {reason}", file=sys.stderr)
    return 0 if s.ok else 2


def _extract_exact(args, dataset, size) -> int:
    from miburi.gesture.train.gtcache import write_gt_cache

    if args.weights or args.width:
        raise MiburiError("--flow exact reads the generator's ground truth: --weights and --width do not apply")
    if args.pool < 1:
        raise MiburiError(f"--pool must be >= 1, got {args.pool}")
    t0 = time.perf_counter()
    n, before = write_gt_cache(dataset, args.out, size=size, pool=args.pool, fmt=args.format,
                               progress=not args.quiet, shard=args.shard)
    print(f"extracted {n}, already done {before} of {n + before} videos (exact flow) in "
          f"{time.perf_counter() - t0:.1f} s; cache: {args.out}")
    return 0
