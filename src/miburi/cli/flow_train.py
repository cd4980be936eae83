"""`miburi flow train | export | report`."""

from __future__ import annotations

import sys

from miburi.cli.args import add_config_flags, config_values, devices, positive_int
from miburi.cli.flow import parse_size, positive_float, with_gesture_data
from miburi.errors import MiburiError
from miburi.flow.losses import LOSS_WEIGHTS
from miburi.flow.models.blocks import NORMS
from miburi.flow.models.encoder import STAGE_NAMES, STEMS
from miburi.flow.models.flownet import ARCH_DEFAULTS
from miburi.flow.models.init import INITS
from miburi.flow.models.prior import list_priors
from miburi.utils.outputs import check_out_dir, check_out_file

# (flag, TrainConfig field, argparse kwargs); defaults are TrainConfig's, so a flag left out on
# --resume means "as the checkpoint had it"
_TRAIN_FLAGS = [
    ("--model", "model", dict(help="network to train (see `miburi flow models`)")),
    ("--width", "width", dict(type=positive_float, help="channel width multiplier (default 1.0)")),
    ("--stem", "stem", dict(choices=list(STEMS), metavar="{block,plain,plain-STAGE}",
                            help="conv1 as the encoder's block (default, the study's networks) or FlowNetS's plain "
                                 "7x7 conv, as ImageNet ResNeXts start; plain-STAGE (e.g. plain-conv3_1): every "
                                 "stage through STAGE plain (docs/results.md, the plateau)")),
    ("--group-width", "group_width", dict(type=positive_int,
                                          help="NeXt blocks: at least N channels per group (ResNeXt's '4d'; default 1: "
                                               "32 groups, depthwise in the narrow first stages)")),
    ("--plain-from", "plain_from", dict(choices=list(STAGE_NAMES[1:]), metavar="STAGE",
                                        help="STAGE (e.g. conv6) and every deeper stage as FlowNetS's plain conv, "
                                             "the network's blocks before it (docs/results.md, the plateau)")),
    ("--prior", "prior", dict(choices=list_priors(), metavar="METHOD",
                              help="a classical method (e.g. dis-fast) whose flow the network refines: it sees image 1 "
                                   "and image 2 warped by that flow and predicts the residual (FlowNet 2.0's stacking "
                                   "with a classical first stage); --init may be a plain network's weights")),
    ("--prior-scale", "prior_scale", dict(type=positive_int, metavar="S",
                                          help="with --prior: the network refines it at 1/S of the input resolution "
                                               "(the prior stays at full resolution; 2 halves the network's cost)")),
    ("--fine", "fine", dict(type=int, choices=[0, 1, 2], metavar="N",
                            help="FlowNetS: N stages after its 1/4 prediction (1: to 1/2, 2: to full resolution), each "
                                 "correcting the upsampled flow from the edges it sees; --init may be weights without "
                                 "them (they start at zero correction)")),
    ("--norm", "norm", dict(choices=list(NORMS),
                            help="the block networks' normalisation: batch (the ImageNet blocks'), group (GroupNorm: no "
                                 "batch statistics) or none. Default: the --init weights' own, else group for the "
                                 "bottleneck networks (NeXt, Inception: under BatchNorm they sit at zero flow for "
                                 "thousands of steps; docs/results.md, the plateau), batch for the others")),
    ("--init", "init", dict(metavar="F.safetensors", help="start from these weights (fine-tuning, e.g. Chairs -> "
                                                          "gestures:); their card sets --model and --width")),
    ("--weight-init", "weight_init", dict(choices=list(INITS),
                                          help="how random weights start: flownet (default; signal-preserving, off "
                                               "FlowNet's no-motion plateau sooner: docs/results.md), flownet-bn0 "
                                               "(and every residual block starting as its shortcut), flownet-even "
                                               "(and every conv before a BatchNorm at one weight scale), flownet-quiet "
                                               "(and every norm layer's scale at 0.2) or torch's "
                                               "defaults (the study's networks before session 15)")),
    ("--dataset", "dataset", dict(help="training set spec, e.g. chairs:ROOT:train")),
    ("--val", "val", dict(help="validation set spec, e.g. chairs:ROOT:test")),
    ("--val-limit", "val_limit", dict(type=positive_int, help="validate on the first N pairs only")),
    ("--steps", "steps", dict(type=positive_int, help="optimizer steps (default: the schedule's; scaled: 2000)")),
    ("--batch", "batch", dict(type=positive_int, help="pairs per step (default 8)")),
    ("--crop", "crop", dict(help="training crop HxW (default 320x448)")),
    ("--lr", "lr", dict(type=positive_float, help="initial learning rate (default 1e-4)")),
    ("--weight-decay", "weight_decay", dict(type=float, help="L2 on conv weights (default 4e-4, as FlowNet)")),
    ("--schedule", "schedule", dict(choices=["short", "long", "scaled"],
                                    help="S_short, S_long, or S_short's halvings scaled into --steps (default)")),
    ("--loss-reduction", "loss_reduction", dict(choices=["sum", "mean"],
                                                help="per scale, EPE summed over pixels (default, Caffe FlowNet's: the "
                                                     "finest scale weighs most) or averaged (every scale by its weight)")),
    ("--loss-weight", "loss_weight", dict(choices=LOSS_WEIGHTS,
                                          help="per pixel: every pixel alike (default), 1 + its true motion in px, or "
                                               "motion-pair: that capped at 8 px and normalised within each pair "
                                               "(fast limbs count: most of a gesturing person stands still)")),
    ("--augment", "augment", dict(choices=["flownet", "geometric", "none"], help="augmentation (default flownet)")),
    ("--precision", "precision", dict(choices=["auto", "bf16", "fp32", "16-mixed"],
                                      help="auto: bf16-mixed where the CPU/GPU has bf16 units, else fp32")),
    ("--devices", "devices", dict(type=devices, help="devices (default 1)")),
    ("--workers", "workers", dict(type=int, help="loader processes (default 0 on <= 2 cores)")),
    ("--seed", "seed", dict(type=int, help="seed of weights, data order and augmentation (default 0)")),
    ("--val-every", "val_every", dict(type=positive_int, help="validate every N steps (default 1000)")),
    ("--log-every", "log_every", dict(type=positive_int, help="log.jsonl line every N steps (default 50)")),
    ("--ckpt-every", "ckpt_every", dict(type=positive_int, help="checkpoint every N steps (default 200)")),
]


def register(sub) -> None:
    p = sub.add_parser("train", help="train a flow network (FlowNet's recipe), resumable")
    add_config_flags(p, _TRAIN_FLAGS)
    p.add_argument("--out", required=True, help="run folder: last.ckpt, log.jsonl, model.safetensors + .json")
    p.add_argument("--resume", nargs="?", const="auto", default=None, metavar="CKPT",
                   help="continue OUT/last.ckpt (or CKPT) with the same data order")
    p.add_argument("--stop-at", type=positive_int, metavar="STEP",
                   help="pause after STEP (checkpointed, weights exported); --resume continues the same schedule")
    p.add_argument("--threads", type=positive_int, help="torch and OpenCV CPU threads (default: all cores; 1 is steadier on a shared machine)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("export", help="training checkpoint -> safetensors + JSON model card")
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--out", required=True, help="F.safetensors (the card goes to F.json)")
    p.add_argument("--val", help="recompute the card's EPE on this data set")
    p.add_argument("--val-limit", type=positive_int)
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("report", help="Table III: EPE per data set, params and runtime of several methods")
    p.add_argument("--methods", required=True,
                   help="comma list: NAME, NAME@WEIGHTS or WEIGHTS.safetensors, e.g. flownets@runs/a/model.safetensors,tvl1")
    p.add_argument("--dataset", action="append", required=True,
                   help="data set spec, repeatable; LABEL=SPEC names the column")
    p.add_argument("--out", required=True, help="output prefix: writes PREFIX.md and PREFIX.csv")
    p.add_argument("--limit", type=positive_int, help="evaluate only the first N pairs of each set")
    p.add_argument("--runtime-size", default="512x384", help="WxH of the runtime measurement (default 512x384)")
    p.add_argument("--repeats", type=positive_int, default=10, help="timed forwards (median reported)")
    p.add_argument("--warmup", type=int, default=2, help="untimed forwards first")
    p.add_argument("--threads", type=positive_int, help="torch CPU threads for evaluation and timing (default: all cores)")
    p.set_defaults(func=cmd_report)


def cmd_train(args) -> int:
    from miburi.flow.train import TrainConfig, parse_crop, train

    with_gesture_data()

    check_out_dir(args.out)
    if args.threads:
        import cv2
        import torch

        torch.set_num_threads(args.threads)
        cv2.setNumThreads(args.threads)  # a --prior's DIS runs in OpenCV
    if args.init and not args.resume:
        _model_of_init(args)
    if not args.resume and args.norm is None and args.model:  # --init: _model_of_init took its card's own, if any
        from miburi.flow.train.config import default_norm

        args.norm = "batch" if args.init else default_norm(args.model)
    explicit, values = config_values(args, _TRAIN_FLAGS, needs=("model", "dataset"), command="flow train")
    if "crop" in values:
        values["crop"] = parse_crop(values["crop"])
    cfg = TrainConfig(out=args.out, progress=not args.quiet, **values)
    card = train(cfg, resume=args.resume or False, explicit=explicit, stop_at=args.stop_at)
    if card:
        epe = f", validation EPE {card['epe']:.3f}" if card.get("epe") is not None else ""
        print(f"{args.out}/model.safetensors: {card['model']} width {card['width']:g}, {card['steps']} steps{epe}")
    return 0


def _model_of_init(args) -> None:
    """--init without --model/--width: the weights' card names them."""
    from pathlib import Path

    from miburi.flow.weights import read_card

    if not Path(args.init).is_file():
        raise MiburiError(f"{args.init}: --init weights not found")
    card = read_card(args.init)
    for dest in ("model", "width"):
        if getattr(args, dest) is None and card.get(dest) is not None:
            setattr(args, dest, card[dest])
    taken = []
    for dest, value in (card.get("arch") or {}).items():
        if dest in ARCH_DEFAULTS and getattr(args, dest) is None:
            setattr(args, dest, value)
            taken.append(f"--{dest.replace('_', '-')} {value}")
    if taken:  # not weights (a prior's scale): said, so a run meant otherwise is caught before hours of training
        print(f"flow train: {', '.join(taken)} from {args.init}'s card (give the flag to change it)", file=sys.stderr)


def cmd_export(args) -> int:
    from miburi.flow.train import export_checkpoint

    with_gesture_data()

    check_out_file(args.out)
    epe = None
    if args.val:
        from miburi.flow.data import parse_dataset_spec
        from miburi.flow.train.checkpoint import load_checkpoint
        from miburi.flow.train.export import model_from_checkpoint
        from miburi.flow.train.monitor import validate

        model = model_from_checkpoint(load_checkpoint(args.checkpoint), args.checkpoint)
        epe = validate(model, parse_dataset_spec(args.val), limit=args.val_limit, bf16=False)
    card = export_checkpoint(args.checkpoint, args.out, epe=epe, epe_dataset=args.val)
    epe_text = f", EPE {card['epe']:.3f} on {card['epe_dataset']}" if card.get("epe") is not None else ""
    print(f"{args.out}: {card['model']} width {card['width']:g}, {card['steps']} steps{epe_text}")
    return 0


def cmd_report(args) -> int:
    from miburi.flow.report import build_report, write_report

    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    for suffix in (".md", ".csv"):
        check_out_file(args.out + suffix)
    w, h = parse_size(args.runtime_size)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    if not methods:
        raise MiburiError("--methods is empty")
    report = build_report(methods, args.dataset, runtime_hw=(h, w), repeats=args.repeats, warmup=args.warmup,
                          limit=args.limit)
    paths = write_report(report, args.out)
    sys.stdout.write(paths["markdown_text"])
    print(f"wrote {paths['md']} and {paths['csv']}")
    return 0
