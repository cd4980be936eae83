"""`miburi gesture familiar`: teach a model to say "I have never seen anything like this"."""

from __future__ import annotations

import sys

from miburi.cli.flow import positive_float
from miburi.cli.gesture import SPEC_HELP
from miburi.errors import MiburiError


def register(sub) -> None:
    p = sub.add_parser("familiar", help="fit a model's open-set rejection: windows unlike its training clips name no gesture",
                       description="Fits class-conditional Gaussians on the model's features of --fit's clips and sets "
                                   "the threshold to --margin x the largest distance among --calibrate's clips (people "
                                   "the model never trained on). Live spotting (`miburi run`) then treats a window "
                                   "further than that as no gesture; `gesture eval` reports how many clips would be. "
                                   "Written into the model folder (familiar.safetensors, card.json).")
    p.add_argument("--model", required=True, metavar="DIR", help="model folder from `miburi gesture train`")
    p.add_argument("--fit", required=True, action="append", metavar="SPEC",
                   help=f"clips to fit on, e.g. the training split (repeatable): {SPEC_HELP}")
    p.add_argument("--fit-cache", action="append", metavar="DIR",
                   help="flow cache of each --fit set, in order (default: flow computed from the videos)")
    p.add_argument("--calibrate", required=True, action="append", metavar="SPEC",
                   help="clips of people the model never trained on: the threshold is chosen here (repeatable)")
    p.add_argument("--calibrate-cache", action="append", metavar="DIR", help="flow cache of each --calibrate set")
    p.add_argument("--margin", type=positive_float, default=2.0,
                   help="threshold = margin x the calibration clips' largest distance (default 2)")
    p.add_argument("--snippets", type=int, default=10, help="snippets per clip, as live windows take them (default 10)")
    p.add_argument("--threads", type=int, help="torch threads (default: torch's choice)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_familiar)


def _pairs(specs: list[str], caches: list[str] | None, flag: str) -> list:
    from miburi.gesture.data.spec import parse_gesture_spec

    if caches is not None and len(caches) != len(specs):
        raise MiburiError(f"--{flag}-cache: give one per --{flag} ({len(specs)}), or none; got {len(caches)}")
    return [(parse_gesture_spec(s), caches[i] if caches else None) for i, s in enumerate(specs)]


def cmd_familiar(args) -> int:
    from miburi.gesture.train.familiar_fit import fit_familiarity
    from miburi.gesture.tsn.opening import open_recognizer

    if args.snippets < 1:
        raise MiburiError(f"--snippets must be >= 1, got {args.snippets}")
    if args.threads is not None:
        if args.threads < 1:
            raise MiburiError(f"--threads must be >= 1, got {args.threads}")
        import torch

        torch.set_num_threads(args.threads)
    fit, cal = _pairs(args.fit, args.fit_cache, "fit"), _pairs(args.calibrate, args.calibrate_cache, "calibrate")
    cached = all(c is not None for _, c in fit + cal)
    rec = open_recognizer(args.model, snippets=args.snippets, with_flow=not cached)
    rec.familiarity = None  # the one being replaced
    entry = fit_familiarity(args.model, rec, fit, cal, margin=args.margin, progress=not args.quiet)
    d = entry["distances"]
    print(f"{args.model}: familiarity threshold {entry['threshold']:.1f} ({args.margin:g} x the largest calibration "
          f"distance {d['calibration']['max']:.1f}; fit clips: median {d['fit']['median']:.1f}, max {d['fit']['max']:.1f})",
          file=sys.stderr)
    return 0
