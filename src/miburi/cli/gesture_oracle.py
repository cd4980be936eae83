"""`miburi gesture oracle`: the ceiling of a generated data set, from the generator's own motion."""

from __future__ import annotations

import json
import sys
import time

from miburi.cli.flow import positive_float
from miburi.cli.gesture import SPEC_HELP
from miburi.errors import MiburiError
from miburi.utils.atomic import atomic_write_text
from miburi.utils.outputs import check_out_file


def register(sub) -> None:
    p = sub.add_parser("oracle", help="classify generated clips from the joint tracks they were rendered from",
                       description="The motion oracle: a logistic regression over every joint's exact track "
                                   "(no pixels, no flow), trained on --train and scored on --test. Its accuracy "
                                   "on unseen people is what the generated gestures allow any recogniser. "
                                   "Needs generated sets (ROOT/generator.json); renders nothing.")
    p.add_argument("--train", required=True, action="append", metavar="SPEC",
                   help=f"{SPEC_HELP}; repeat for sets of other generator seeds (their clip ids repeat)")
    p.add_argument("--test", required=True, metavar="SPEC", help=SPEC_HELP)
    p.add_argument("--val", metavar="SPEC", help="choose C on this set (default: C=10)")
    p.add_argument("--C", type=positive_float, help="regularisation (inverse strength); overrides --val")
    p.add_argument("--json", metavar="F", help="write the result (the shape of `gesture eval --json`)")
    p.add_argument("--confusion", metavar="PNG", help="write the confusion matrix")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_oracle)


def cmd_oracle(args) -> int:
    from miburi.gesture.data.spec import parse_gesture_spec
    from miburi.gesture.oracle import DEFAULT_C, MotionOracle, choose_C, features_of, labels_in, report

    if args.confusion and not args.confusion.lower().endswith(".png"):
        raise MiburiError(f"--confusion {args.confusion}: expected a .png file")
    check_out_file(args.json, "--json")  # before the features are read and the model fitted
    check_out_file(args.confusion, "--confusion")
    t0 = time.perf_counter()
    import numpy as np

    trains, test = [parse_gesture_spec(t) for t in args.train], parse_gesture_spec(args.test)
    classes = list(trains[0].classes)
    classes += [c for t in trains[1:] for c in t.classes if c not in classes]
    progress = not args.quiet
    X = np.concatenate([features_of(t, progress=progress) for t in trains])
    y = np.concatenate([labels_in(t, classes) for t in trains])
    Xt, yt = features_of(test, progress=progress), labels_in(test, classes)
    C, scores = (args.C, None) if args.C else (DEFAULT_C, None)
    if args.val and not args.C:
        val = parse_gesture_spec(args.val)
        C, scores = choose_C(X, y, features_of(val, progress=progress), labels_in(val, classes), classes)
        print("validation accuracy by C: " + ", ".join(f"C={c:g} {100 * s:.1f}%" for c, s in scores.items()))
    pred = MotionOracle(classes, C).fit(X, y).predict(Xt)
    res = report(test, classes, yt, pred)
    res.update({"method": "motion-oracle", "train": "+".join(args.train), "test": args.test, "val": args.val, "C": C,
                "validation": {str(k): v for k, v in (scores or {}).items()}, "train_videos": len(y),
                "seconds": time.perf_counter() - t0})
    if args.json:
        atomic_write_text(args.json, json.dumps(res, indent=1) + "\n")
    if args.confusion:
        from miburi.gesture.train.evaluate import save_confusion_png

        save_confusion_png(args.confusion, res)
    print(f"motion oracle (C={C:g}, {len(y)} training clips): accuracy {100 * res['accuracy']:.1f}% "
          f"({res['videos']} videos) in {res['seconds']:.1f} s")
    for name, a in res["per_class"].items():
        if a is not None and a < 1:
            print(f"  {name:<16} {100 * a:5.1f}%", file=sys.stdout)
    return 0
