"""`miburi bench`: machine ceilings, flow networks, classical flow, training — measured in one run."""

from __future__ import annotations

import sys
from pathlib import Path

from miburi.errors import MiburiError
from miburi.utils.outputs import check_out_file


def register(sub) -> None:
    p = sub.add_parser("bench", help="measure the machine's ceilings and every flow path on it",
                       description="Measures (never asserts) ceilings, flow-network and classical-flow latency, "
                                   "training throughput and the deployed network's profile. Default run ~20 min "
                                   "on 2 cores, --quick ~2 min.")
    p.add_argument("--quick", action="store_true", help="small run (~2 min): the deployed network at 320x240, all sections")
    p.add_argument("--json", metavar="F", help="write all results as JSON")
    p.add_argument("--md", metavar="F", help="also write the Markdown report to F (always printed)")
    p.add_argument("--models", help="'all' or NAME[@WIDTH],... (default flownets,attflownext32 at --widths)")
    p.add_argument("--zoo", help="other networks timed in one config (bf16 eager, fp32 on a CPU without bf16): 'all' (default: the whole zoo "
                   "at width 1 and the deployed width), 'none', or NAME[@WIDTH],...")
    p.add_argument("--zoo-sizes", help="sizes the zoo is timed at: WxH,... or 'all' (= --sizes; default 320x240, "
                   "which keeps the default run at ~20 min here)")
    p.add_argument("--widths", default="1.0,0.5", help="widths for --models given without @ (default 1.0,0.5)")
    p.add_argument("--deployed", default="attflownext32@0.5", help="the deployed network NAME@WIDTH, always "
                   "benchmarked and profiled (default attflownext32@0.5)")
    p.add_argument("--sizes", help="WxH,... (default 320x240,512x384,640x480; --quick 320x240)")
    p.add_argument("--configs", help="PRECISION:BACKEND,... of fp32|bf16 and eager|compile|onnxruntime "
                   "(default fp32:eager,bf16:eager,bf16:compile,fp32:onnxruntime)")
    p.add_argument("--classical", help="classical methods, or 'none' (default tvl1,farneback,dis-*)")
    p.add_argument("--train", help="network NAME@WIDTH for training throughput (default: --deployed)")
    p.add_argument("--train-size", help="WxH of the training batch (default 448x320, FlowNet's crop)")
    p.add_argument("--train-steps", type=int, help="timed training steps (default 5, --quick 1)")
    p.add_argument("--repeats", type=int, help="timed runs per row (default 10, --quick 5)")
    p.add_argument("--warmup", type=int, help="untimed runs first (default 2, --quick 1)")
    p.add_argument("--max-seconds", type=float, help="stop a row's runs (after 3) past this many seconds")
    p.add_argument("--matmul-n", type=int, help="fp32 matmul size for the ceilings (bf16 uses 2x; default 2048)")
    p.add_argument("--threads", type=int, help="torch threads (default: torch's, = cores)")
    p.add_argument("--sections", help="only these sections (and what they need), e.g. ceilings,flow")
    p.add_argument("--accuracy", metavar="F.json", help="method -> EPE/accuracy: adds a speed-accuracy plot")
    p.add_argument("--plot", metavar="F.png", default="out/bench/speed_accuracy.png", help="where the plot goes")
    p.add_argument("--plot-size", default="320x240", help="size whose latencies the plot uses (default 320x240, "
                   "where every network and classical method is timed)")
    p.set_defaults(func=cmd_bench)


def _net(text: str, default_width: float | None = None) -> list[tuple[str, float]]:
    from miburi.flow.models import model_info

    name, _, width = text.strip().partition("@")
    model_info(name)  # unknown name -> MiburiError listing the known ones
    try:
        widths = [float(width)] if width else [default_width if default_width is not None else 1.0]
    except ValueError:
        raise MiburiError(f"bad width in {text!r}: want NAME@WIDTH, e.g. flownets@0.5") from None
    if not all(0 < w <= 8 for w in widths):
        raise MiburiError(f"width must be in (0, 8], got {text!r}")
    return [(name.lower(), w) for w in widths]


def _models(text: str, widths: list[float]) -> list[tuple[str, float]]:
    from miburi.flow.models import list_models

    names = list_models() if text.strip().lower() == "all" else [t for t in text.split(",") if t.strip()]
    out = []
    for t in names:
        out += _net(t) if "@" in t else [n for w in widths for n in _net(t, w)]
    return out


def _configs(text: str) -> list[tuple[str, str]]:
    out = []
    for item in text.split(","):
        precision, _, backend = item.strip().partition(":")
        if precision not in ("fp32", "bf16") or backend not in ("eager", "compile", "onnxruntime"):
            raise MiburiError(f"bad config {item!r}: want PRECISION:BACKEND, fp32|bf16 : eager|compile|onnxruntime")
        if precision == "bf16" and backend == "onnxruntime":
            raise MiburiError("bf16:onnxruntime: the onnxruntime backend runs fp32 only on CPU")
        out.append((precision, backend))
    return out


def build_config(args):
    from miburi.cli.flow import parse_size
    from miburi.flow.classical import list_classical
    from miburi.perf.sections import BenchConfig

    over: dict = {}
    widths = [float(w) for w in args.widths.split(",") if w.strip()] if args.widths else [1.0]
    over["deployed"] = _net(args.deployed)[0]
    over["train"] = _net(args.train)[0] if args.train else over["deployed"]
    if args.models:
        over["models"] = _models(args.models, widths)
    elif not args.quick:
        over["models"] = _models("flownets,attflownext32", widths)
    zoo = (args.zoo or ("none" if args.quick else "all")).strip().lower()
    if zoo != "none":
        over["zoo"] = _models(zoo, sorted({1.0, over["deployed"][1]}))
    if args.accuracy:  # the networks with a value are timed too, so each has a point on the plot
        from miburi.flow.models import list_models
        from miburi.perf.plot import read_accuracy

        _, values = read_accuracy(args.accuracy)
        named = [n for key in values if key.partition("@")[0] in list_models() for n in _net(key)]
        over["zoo"] = list(dict.fromkeys(over.get("zoo", []) + named))
    if args.sizes:
        over["sizes"] = [parse_size(s) for s in args.sizes.split(",") if s.strip()]
    if args.zoo_sizes:
        text = args.zoo_sizes.strip().lower()
        over["zoo_sizes"] = (over.get("sizes") or BenchConfig().sizes) if text == "all" else \
            [parse_size(t) for t in text.split(",") if t.strip()]
    if args.configs:
        over["configs"] = _configs(args.configs)
    if args.classical:
        names = [] if args.classical.strip().lower() == "none" else [c.strip().lower() for c in args.classical.split(",")]
        unknown = [n for n in names if n not in list_classical()]
        if unknown:
            raise MiburiError(f"unknown classical method(s) {', '.join(unknown)}; known: {', '.join(list_classical())}")
        over["classical"] = names
    if args.train_size:
        over["train_size"] = parse_size(args.train_size)
    for name, key in (("matmul-n", "matmul_n"), ("train-steps", "train_steps"), ("repeats", "repeats"), ("warmup", "warmup"),
                      ("max-seconds", "max_seconds")):
        value = getattr(args, key)
        if value is not None:
            if not (value > 0 or (key == "warmup" and value == 0)):
                raise MiburiError(f"--{name} must be > 0, got {value}")
            over[key] = value
    if args.sections:
        over["sections"] = [s.strip() for s in args.sections.split(",") if s.strip()]
    return BenchConfig.quick_config(**over) if args.quick else BenchConfig(**over)


def cmd_bench(args) -> int:
    import torch

    from miburi.cli.flow import parse_size
    from miburi.perf.report import markdown, write_json
    from miburi.perf.run import run_bench
    from miburi.utils.atomic import atomic_write_text

    check_out_file(args.json, "--json")  # before minutes of measuring, not after them
    check_out_file(args.md, "--md")
    if args.accuracy:
        check_out_file(args.plot, "--plot")
    if args.threads is not None:
        if args.threads < 1:
            raise MiburiError(f"--threads must be >= 1, got {args.threads}")
        torch.set_num_threads(args.threads)
    config = build_config(args)
    w, h = parse_size(args.plot_size)
    log = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731 - progress on stderr, report on stdout
    ctx, sections = run_bench(config, accuracy=args.accuracy, plot_path=args.plot if args.accuracy else None,
                              plot_size=f"{w}x{h}", log=log)
    text = markdown(sections, ctx)
    print(text)
    if args.md:
        atomic_write_text(Path(args.md), text)
    if args.json:
        write_json(args.json, ctx)
        log(f"wrote {args.json}")
    return 0
