"""`miburi gesture train | eval`: TSN's optical-flow branch."""

from __future__ import annotations

import json
import sys

from miburi.cli.args import add_config_flags, check_device, config_values, devices, positive_int
from miburi.cli.flow import parse_size, positive_float
from miburi.cli.gesture import SPEC_HELP
from miburi.errors import MiburiError
from miburi.utils.outputs import check_out_dir, check_out_file

# (flag, config field, argparse kwargs); a flag left out on --resume means "as the checkpoint had it"
_TRAIN_FLAGS = [
    ("--dataset", "dataset", dict(help=f"training split: {SPEC_HELP}")),
    ("--flow", "flow", dict(metavar="METHOD|cache:DIR",
                            help="flow computed on the fly by METHOD (network or classical), or read from a "
                                 "cache written by `miburi gesture extract-flow`")),
    ("--flow-weights", "flow_weights", dict(metavar="F", help="flow network weights (safetensors + card)")),
    ("--flow-size", "flow_size", dict(metavar="WxH", help="frame size for on-the-fly flow "
                                                          "(default 340x256 for bninception, 170x128 for small)")),
    ("--flow-pool", "flow_pool", dict(type=positive_int, metavar="N", help="average-pool on-the-fly flow by N "
                                                                             "(a cache records its own; default 1)")),
    ("--backbone", "backbone", dict(choices=["bninception", "small"], help="TSN backbone (default small)")),
    ("--segments", "segments", dict(type=positive_int, help="K segments per video in training (default 3)")),
    ("--length", "length", dict(type=positive_int, help="flow fields per snippet (default 5, TSN's): longer "
                                                          "snippets see more of a gesture per score")),
    ("--input-size", "input_size", dict(type=positive_int, help="crop side (default 224 bninception, 112 small)")),
    ("--end-to-end", "end_to_end", dict(action="store_const", const=True,
                                        help="train the flow network with TSN (gradients flow into it)")),
    ("--consensus", "consensus", dict(choices=["avg", "order"],
                                      help="avg: TSN's average of the snippet scores (default); order: a classifier "
                                           "per segment, so the order of motions counts (pick vs drop)")),
    ("--partial-none", "partial_none", dict(type=float, metavar="P",
                                            help="share of gesture samples cut to part of the gesture and labelled "
                                                 "none, so live spotting waits for the whole gesture (default 0)")),
    ("--dropout", "dropout", dict(type=float, help="dropout before the classifier (default 0.7, TSN's)")),
    ("--steps", "steps", dict(type=positive_int, help="optimizer steps")),
    ("--epochs", "epochs", dict(type=positive_float, help="passes over the training videos (default 80)")),
    ("--batch", "batch", dict(type=positive_int, help="videos per step (default 8)")),
    ("--lr", "lr", dict(type=positive_float, help="initial lr (default 0.005 sgd, 0.001 adam), x0.1 at 60%%, 90%%")),
    ("--flow-lr", "flow_lr", dict(type=positive_float, help="flow network lr end-to-end (Adam, default 1e-5)")),
    ("--optimizer", "optimizer", dict(choices=["sgd", "adam"], help="sgd (TSN's, momentum 0.9) or adam")),
    ("--weight-decay", "weight_decay", dict(type=float, help="default 5e-4 (TSN)")),
    ("--init", "init", dict(metavar="DIR", help="start from this trained model folder's TSN weights (e.g. to "
                                                "fine-tune a fixed-flow model end to end); a model of other "
                                                "classes gives its backbone and a new classifier (your own "
                                                "vocabulary from models/gesture)")),
    ("--rgb-weights", "rgb_weights", dict(metavar="F", help="RGB-trained backbone (e.g. ImageNet BN-Inception) "
                                                            "for cross-modality initialisation")),
    ("--partial-bn", "partial_bn", dict(choices=["auto", "on", "off"],
                                        help="freeze all BN but the first (auto: on with --rgb-weights)")),
    ("--flow-loss", "flow_loss", dict(type=float, help="end-to-end: weight of the EPE to exact ground truth "
                                                        "where the data set has it (default 0.1; 0 = off)")),
    ("--precision", "precision", dict(choices=["auto", "bf16", "fp32", "16-mixed"],
                                      help="auto: bf16-mixed where the CPU/GPU has bf16 units, else fp32")),
    ("--devices", "devices", dict(type=devices, help="devices (default 1)")),
    ("--workers", "workers", dict(type=int, help="loader processes (default 0 on <= 2 cores)")),
    ("--seed", "seed", dict(type=int, help="seed of weights, data order and augmentation (default 0)")),
    ("--log-every", "log_every", dict(type=positive_int, help="train/log.jsonl line every N steps (default 10)")),
    ("--ckpt-every", "ckpt_every", dict(type=positive_int, help="checkpoint every N steps (default 100)")),
]


def register(sub) -> None:
    p = sub.add_parser("train", help="train TSN's flow branch (resumable); exports a model folder",
                       description="Writes DIR/model.safetensors, DIR/card.json (and DIR/flow.safetensors for a "
                                   "flow network); training state goes to DIR/train/.")
    add_config_flags(p, _TRAIN_FLAGS)
    p.add_argument("--out", required=True, metavar="DIR", help="model folder")
    p.add_argument("--resume", action="store_true",
                   help="continue DIR/train/last.ckpt: the same data, augmentation and dropout draws, so the weights "
                        "are those of an uninterrupted run")
    p.add_argument("--stop-at", type=positive_int, metavar="STEP",
                   help="pause after this step (checkpointed and exported; --resume finishes the same schedule)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("eval", help="accuracy, confusion and recognition runtime of a model folder")
    p.add_argument("--dataset", required=True, help=f"test split: {SPEC_HELP}")
    p.add_argument("--checkpoint", metavar="DIR", help="model folder from `miburi gesture train` (default: the shipped one)")
    p.add_argument("--json", metavar="F", help="write the metrics here (a killed run resumes from F.partial.jsonl)")
    p.add_argument("--confusion", metavar="F.png", help="write the confusion matrix image here")
    p.add_argument("--flow-cache", metavar="DIR",
                   help="read the flow from this cache (`gesture extract-flow` with the model's method, size and "
                        "pool) instead of computing it: fast, and the only way for a model trained on exact flow")
    p.add_argument("--crops", type=int, choices=[1, 10], default=1, help="1 centre crop or TSN's 10 crops")
    p.add_argument("--snippets", type=positive_int, help="snippets per video (default: the model card's; TSN's 25)")
    p.add_argument("--whole-frame-flow", action="store_true",
                   help="compute flow over the whole frame; by default a centre crop's model computes only the "
                        "columns the crop reads, 16 px wider each side (less flow to compute; borderline clips may change "
                        "label: docs/performance.md)")
    p.add_argument("--limit", type=positive_int, help="only the first N videos")
    p.add_argument("--every", type=positive_int, metavar="K",
                   help="every K-th video (a spread subset: every class and person; before --limit)")
    p.add_argument("--precision", choices=["auto", "bf16", "fp32"], default="auto")
    p.add_argument("--device", default="cpu", help="torch device (default cpu)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_eval)


def cmd_train(args) -> int:
    from miburi.gesture.train import TSNTrainConfig, train

    check_out_dir(args.out)
    explicit, values = config_values(args, _TRAIN_FLAGS, needs=("dataset", "flow"), command="gesture train")
    if "flow_size" in values:
        values["flow_size"] = parse_size(values["flow_size"])
    cfg = TSNTrainConfig(out=args.out, progress=not args.quiet, **values)
    card = train(cfg, resume=args.resume, explicit=explicit, stop_at=args.stop_at)
    if card:
        acc = card.get("train_accuracy")
        acc_text = f", last train accuracy {100 * acc:.1f}%" if acc is not None else ""
        print(f"{args.out}: TSN/{card['backbone']} on {card['flow']['method']} flow, {len(card['classes'])} classes, "
              f"{card['steps']} steps{acc_text}")
    return 0


def _check_outputs(args) -> None:
    from pathlib import Path

    check_device(args.device)
    if args.confusion:
        import matplotlib.figure

        suffix = Path(args.confusion).suffix.lstrip(".").lower()
        formats = set(matplotlib.figure.Figure().canvas.get_supported_filetypes())
        if suffix not in formats:
            raise MiburiError(f"--confusion {args.confusion}: an image name (.png, .svg, .pdf, ...), "
                              f"got {'.' + suffix if suffix else 'no suffix'}")
    check_out_file(args.json, "--json")
    check_out_file(args.confusion, "--confusion")


def cmd_eval(args) -> int:
    from miburi.gesture.data.spec import parse_gesture_spec
    from miburi.gesture.train.evaluate import evaluate, open_journal, save_confusion_png
    from miburi.gesture.tsn.opening import open_recognizer
    from miburi.utils.atomic import atomic_write_text

    if args.checkpoint is None:
        from miburi.assets import shipped_gesture_model

        args.checkpoint = shipped_gesture_model()
        if args.checkpoint is None:
            raise MiburiError("no --checkpoint and no shipped model (models/gesture)")
    _check_outputs(args)  # before minutes of evaluation, not after them
    rec = open_recognizer(args.checkpoint, crops=args.crops, snippets=args.snippets, device=args.device,
                          precision=args.precision, with_flow=args.flow_cache is None,
                          **({"flow_margin": None} if args.whole_frame_flow else {}))
    dataset = parse_gesture_spec(args.dataset).every(args.every).head(args.limit)
    journal = open_journal(args.json, rec, dataset, args.checkpoint, cache=args.flow_cache) if args.json else None
    if journal is not None and journal.done:
        print(f"{journal.path}: resuming, {len(journal.done)} of {len(dataset.items)} videos done", file=sys.stderr)
    result = evaluate(rec, dataset, where=args.checkpoint, progress=not args.quiet, journal=journal,
                      cache=args.flow_cache)
    result["checkpoint"] = str(args.checkpoint)
    result["flow_cache"] = args.flow_cache
    if args.json:
        atomic_write_text(args.json, json.dumps(result, indent=1) + "\n")
        journal.close()
    if args.confusion:
        save_confusion_png(args.confusion, result)
    worst = sorted(((v, c) for c, v in result["per_class"].items() if v is not None))[:3]
    print(f"accuracy {100 * result['accuracy']:.2f}% on {result['videos']} videos "
          f"({len(result['failed'])} failed); {result['seconds_per_video']:.3f} s/video recognition "
          f"(flow {result['seconds_breakdown']['flow']:.3f} s, TSN {result['seconds_breakdown']['tsn']:.3f} s)")
    print("lowest classes: " + ", ".join(f"{c} {100 * v:.0f}%" for v, c in worst), file=sys.stderr)
    return 0
