"""`miburi gesture idt`: the iDT + Fisher vector + linear SVM baseline of the paper's Table IV."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from miburi.cli.flow import parse_size, positive_float
from miburi.cli.gesture import SPEC_HELP
from miburi.errors import MiburiError
from miburi.utils.atomic import atomic_write_text
from miburi.utils.outputs import check_out_dir, check_out_file

KINDS = ("traj", "hog", "hof", "mbhx", "mbhy")  # kept here so building the parser does not load cv2


def register(sub) -> None:
    p = sub.add_parser(
        "idt", help="iDT + Fisher vectors + linear SVM baseline: train, evaluate, classify",
        description="Train on --train and report accuracy on --test; or load --model DIR to evaluate --test "
                    "or classify VIDEO files. Features are cached per video in OUT/features (a rerun resumes); "
                    "the model goes to OUT/model, results to OUT/results.json.")
    p.add_argument("videos", nargs="*", metavar="VIDEO", help="clips to classify with --model")
    p.add_argument("--train", metavar="SPEC", help=SPEC_HELP)
    p.add_argument("--test", metavar="SPEC", help=SPEC_HELP)
    p.add_argument("--model", metavar="DIR", help="a trained model (a model folder or a previous --out)")
    p.add_argument("--gmm-k", type=int, default=256, help="GMM components per descriptor (default 256)")
    p.add_argument("--samples", type=int, default=256_000,
                   help="training descriptors sampled to fit PCA + GMM (default 256000)")
    p.add_argument("--descriptors", default=",".join(KINDS),
                   help=f"comma-separated descriptor kinds to encode (default {','.join(KINDS)}; "
                        "a --model keeps its own)")
    p.add_argument("--C", type=positive_float, default=100.0, help="SVM C (default 100, Wang & Schmid's)")
    p.add_argument("--size", help="frame size WxH features are extracted at (default 320x240; a model keeps its own)")
    p.add_argument("--no-stabilize", action="store_true",
                   help="no camera-motion compensation (plain dense trajectories)")
    p.add_argument("--out", default="runs/idt", help="output folder: features/, model/, results.json (default runs/idt)")
    p.add_argument("--json", metavar="F", help="also write the results JSON here")
    p.add_argument("--workers", type=int, default=1, help="parallel extraction processes (default 1)")
    p.add_argument("--limit", type=int, help="only the first N videos of each set")
    p.add_argument("--every", type=int, metavar="K", help="every K-th video of each set (a spread subset; before --limit)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_idt)


def _check(args) -> list[str]:
    for name in ("gmm_k", "samples", "workers"):
        if getattr(args, name) < 1:
            raise MiburiError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.limit is not None and args.limit < 1:
        raise MiburiError(f"--limit must be >= 1, got {args.limit}")
    if args.every is not None and args.every < 1:
        raise MiburiError(f"--every must be >= 1, got {args.every}")
    kinds = [k.strip() for k in args.descriptors.split(",") if k.strip()]
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds or len(set(kinds)) != len(kinds):
        raise MiburiError(f"--descriptors {args.descriptors!r}: expected distinct kinds among {', '.join(KINDS)}")
    if args.model and args.train:
        raise MiburiError("--model loads a trained model; with --train the new model is saved to OUT/model")
    if not args.model and not args.train:
        raise MiburiError("give --train SPEC (and --test SPEC) to train, or --model DIR to use a trained model")
    if args.videos and not args.model:
        raise MiburiError("VIDEO arguments are classified with --model DIR")
    if args.model and not (args.videos or args.test):
        raise MiburiError("with --model, give --test SPEC to evaluate or VIDEO files to classify")
    check_out_dir(args.out)
    check_out_file(args.json, "--json")
    return kinds


def cmd_idt(args) -> int:
    kinds = _check(args)
    from miburi.gesture.data.spec import parse_gesture_spec
    from miburi.gesture.idt.model import IDTModel
    from miburi.gesture.idt.pipeline import FeatureCache, classify_video, ensure_features, evaluate, train
    from miburi.gesture.idt.trajectories import IDTParams

    out = Path(args.out)
    progress = not args.quiet
    if args.model:
        model = IDTModel.load(args.model)
        if args.size and parse_size(args.size) != tuple(model.size):
            raise MiburiError(f"--size {args.size} differs from the model's {model.size[0]}x{model.size[1]}")
    else:
        size = parse_size(args.size or "320x240")
        params = IDTParams(stabilize=not args.no_stabilize)
        trainset = parse_gesture_spec(args.train).every(args.every).head(args.limit)
        cache = FeatureCache(out / "features", size=size, params=params)
        t0 = time.perf_counter()
        ensure_features(trainset, cache, workers=args.workers, progress=progress)
        t1 = time.perf_counter()
        model = train(trainset, cache, kinds=tuple(kinds), k=args.gmm_k, samples=args.samples, C=args.C,
                      seed=args.seed, progress=progress)
        model.meta["train_seconds"] = {"features": t1 - t0, "fit": time.perf_counter() - t1}
        model.save(out / "model")
        print(f"trained on {len(trainset)} videos ({len(model.classes)} classes, K={args.gmm_k}, "
              f"{model.coef.shape[1]}-d Fisher vectors) in {time.perf_counter() - t0:.1f} s; "
              f"train accuracy {100 * model.meta['train_accuracy']:.1f}%; model: {out / 'model'}")
    for video in args.videos:
        name, scores, seconds = classify_video(model, video)
        print(f"{video}\t{name}\t{float(scores.max()):+.3f}\t{seconds:.2f} s")
    if not args.test:
        return 0
    testset = parse_gesture_spec(args.test).every(args.every).head(args.limit)
    cache = FeatureCache(out / "features", size=tuple(model.size), params=model.params)
    ensure_features(testset, cache, workers=args.workers, progress=progress)
    res = evaluate(model, testset, cache, progress=progress)
    res.update({"method": "idt+fv+svm", "train": args.train, "test": args.test, "model": str(args.model or out / "model"),
                "size": list(model.size), "gmm_k": model.meta.get("gmm_k"), "descriptors": list(model.kinds)})
    text = json.dumps(res, indent=2) + "\n"
    atomic_write_text(out / "results.json", text)
    if args.json:
        atomic_write_text(args.json, text)
    _report(res)
    return 0


def _report(res: dict) -> None:
    s = res["seconds"]
    acc = "n/a (no labels)" if res["accuracy"] is None else f"{100 * res['accuracy']:.1f}% ({res['labelled']} videos)"
    print(f"accuracy {acc}; {res['seconds_per_video']:.2f} s/video (extract {s['extract']:.2f} + "
          f"encode {s['encode']:.3f} + classify {s['classify']:.4f}); "
          f"{res['trajectories_per_video']:.0f} trajectories/video")
    for name, a in res["per_class"].items():
        if a is not None:
            print(f"  {name:<16} {100 * a:5.1f}%", file=sys.stdout)
