"""`miburi data chairs`: make a FlyingChairs-style set with exact flow (real Chairs is not
downloadable here). Rerunning the same command resumes; the output reads as ``chairs:DIR``."""

from __future__ import annotations

import json

from miburi.cli.args import fraction as _fraction
from miburi.cli.args import positive_int as _positive
from miburi.cli.args import size_wh


def register(sub) -> None:
    from miburi.flow.data.synth_chairs import CHAIRS_TEST_FRACTION

    p = sub.add_parser("chairs", help="generate a FlyingChairs-style set with exact ground-truth flow",
                       description=__doc__)
    p.add_argument("--out", required=True, help="output folder (FlyingChairs layout)")
    p.add_argument("--pairs", type=_positive, required=True, help="number of image pairs")
    p.add_argument("--size", type=size_wh(min_side=16), default=(512, 384), help="WxH (default 512x384, as Chairs)")
    p.add_argument("--seed", type=int, default=0, help="pair i depends only on (seed, i)")
    p.add_argument("--workers", type=_positive, help="processes (default: all usable cores)")
    p.add_argument("--images", help="folder of photos to crop textures from (default: procedural)")
    p.add_argument("--test-fraction", type=_fraction, default=CHAIRS_TEST_FRACTION,
                   help=f"share of pairs labelled test in the split file (default {CHAIRS_TEST_FRACTION:.4f}, "
                        "as the real 640/22872)")
    light = p.add_mutually_exclusive_group()
    light.add_argument("--photometric", action="store_true",
                       help="mild brightness/contrast change in frame 2 (off by default)")
    light.add_argument("--clean", action="store_true",
                       help="exact brightness constancy: no photometric change at all")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_chairs)


def cmd_chairs(args) -> int:
    from miburi.flow.data.synth_chairs import generate_chairs, list_images

    width, height = args.size
    images = list_images(args.images) if args.images else ()
    stats = generate_chairs(args.out, pairs=args.pairs, width=width, height=height, seed=args.seed,
                            workers=args.workers, images=images, test_fraction=args.test_fraction,
                            photometric=args.photometric and not args.clean,
                            progress=not args.quiet)
    if args.json:
        print(json.dumps(stats))
    else:
        rate = f", {stats['pairs_per_s']:.1f} pairs/s" if stats["generated"] else ""
        print(f"{args.out}: {stats['generated']} pairs written, {stats['skipped']} already done "
              f"({stats['workers']} workers{rate}); split: {stats['train']} train, {stats['test']} test")
    return 0
