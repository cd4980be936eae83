"""`miburi data gestures` (a synthetic MIBURI set with exact flow; rerun to resume) and
`miburi data export-flow` (one frame pair's ground-truth flow as .flo, plus the person mask)."""

from __future__ import annotations

import json
import sys

from miburi.cli.args import int_at_least as _int_at_least
from miburi.cli.args import number_in, size_wh
from miburi.utils.cores import usable_cores


def register(sub) -> None:
    p = sub.add_parser("gestures", help="generate a synthetic MIBURI-style gesture set with exact flow",
                       description=__doc__)
    p.add_argument("--out", required=True, help="output root (MIBURI layout, reads as miburi:DIR)")
    p.add_argument("--users", type=_int_at_least(1), default=15, help="number of users (default 15)")
    p.add_argument("--reps", type=_int_at_least(0), default=4,
                   help="repetitions per user (default 4; 4 = test); 0 with --negatives: none clips only")
    p.add_argument("--first-rep", type=_int_at_least(1), default=1,
                   help="number repetitions from here (default 1): more clips of the same people under new ids")
    p.add_argument("--size", type=size_wh(min_side=32, even=True), default=(640, 480), help="WxH (default 640x480)")
    p.add_argument("--fps", type=number_in(1, 240), default=30.0, help="frame rate (default 30)")
    p.add_argument("--seed", type=int, default=0, help="a new seed gives new, unseen users")
    p.add_argument("--negatives", type=_int_at_least(0), default=0, help="number of `none` clips (default 0)")
    p.add_argument("--negative-kinds", metavar="K,K",
                   help="none clips take these kinds in turn (still, walk, scratch, distractor, gesticulate; default: each "
                        "drawn by chance from the first four)")
    p.add_argument("--workers", type=_int_at_least(1), default=None, help="processes (default: usable cores)")
    p.add_argument("--clean", action="store_true",
                   help="no camera shake, lighting change, blur, noise or random distractors")
    p.add_argument("--gestures", help="comma-separated subset of the ten gestures (default: all)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_gestures)

    p = sub.add_parser("export-flow", help="write one frame pair's exact flow of a generated gesture clip")
    p.add_argument("--dataset", required=True, help="miburi:ROOT (or ROOT)")
    p.add_argument("--clip", required=True, help="<gesture>/u<UU>_r<R>, e.g. pick-bag/u01_r1")
    p.add_argument("--frame", type=_int_at_least(1), required=True, help="1-based N: flow from N to N+1")
    p.add_argument("--out", required=True, help="output .flo")
    p.add_argument("--mask", help="also write the person mask of frame N as PNG")
    p.set_defaults(func=cmd_export_flow)


def cmd_gestures(args) -> int:
    from miburi.errors import MiburiError
    from miburi.gesture.layout import GESTURES
    from miburi.gesture.synth.dataset import GenOptions, generate

    gestures = tuple(g.strip() for g in args.gestures.split(",") if g.strip()) if args.gestures else GESTURES
    kinds = tuple(k.strip() for k in args.negative_kinds.split(",") if k.strip()) if args.negative_kinds else None
    if args.reps == 0 and args.negatives == 0:
        raise MiburiError("--reps 0 makes no gesture clips: give --negatives N for a set of none clips")
    if kinds is not None and not kinds:
        raise MiburiError("--negative-kinds is empty")
    workers = args.workers or usable_cores()
    opts = GenOptions(out=args.out, users=args.users, reps=args.reps, size=args.size, fps=args.fps,
                      seed=args.seed, negatives=args.negatives, workers=workers, clean=args.clean,
                      gestures=gestures, first_rep=args.first_rep, negative_kinds=kinds)
    summary = generate(opts, progress=not args.quiet)
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{args.out}: {summary['clips']} clips ({summary['rendered']} rendered, {summary['skipped']} "
              f"already done), {summary['frames']} frames in {summary['seconds']:.1f} s "
              f"({summary['fps']:.1f} frames/s)", file=sys.stderr)
    return 0


def dataset_root(spec: str) -> str:
    """'miburi:ROOT[:split]' or a bare ROOT -> ROOT (a clip is named whole, so a split suffix, as
    the other commands take, says nothing here); other kinds are not gesture sets."""
    from miburi.errors import MiburiError

    kind, sep, rest = spec.partition(":")
    if sep and len(kind) > 1:  # not a Windows drive letter
        if kind != "miburi":
            raise MiburiError(f"--dataset {spec!r}: export-flow reads generated gesture sets (miburi:ROOT)")
        root, colon, split = rest.rpartition(":")
        return root if colon and split in ("train", "test", "all") else rest
    return spec


def cmd_export_flow(args) -> int:
    import numpy as np

    from miburi.flow.io import write_flo, write_image
    from miburi.gesture.layout import parse_clip_id
    from miburi.gesture.synth.gt import GroundTruth
    from miburi.utils.outputs import check_out_file

    check_out_file(args.out)
    root = dataset_root(args.dataset)
    clip = parse_clip_id(args.clip)
    gt = GroundTruth.of(root, clip)
    flow = gt.flow(args.frame)
    write_flo(args.out, flow)
    if args.mask:
        write_image(args.mask, gt.person_mask(args.frame).astype(np.uint8) * 255)
    mag = np.linalg.norm(flow, axis=2)
    print(f"{args.out}: {clip} frame {args.frame}->{args.frame + 1}, {flow.shape[1]}x{flow.shape[0]}, "
          f"max |flow| {mag.max():.2f} px", file=sys.stderr)
    return 0
