"""`miburi flow models | infer | eval`."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from miburi.cli.args import positive_float  # noqa: F401  (re-exported for other commands)
from miburi.errors import MiburiError
from miburi.utils.outputs import check_out_file
from miburi.utils.sizes import parse_size  # noqa: F401  (re-exported for other commands)


def register(sub) -> None:
    p = sub.add_parser("models", help="list the flow networks with params and GFLOPs")
    p.add_argument("--width", type=positive_float, default=1.0, help="channel width multiplier (1.0 = paper)")
    p.add_argument("--size", default="512x384", help="WxH for the GFLOP count (default 512x384)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=cmd_models)

    p = sub.add_parser("infer", help="estimate flow between two images")
    p.add_argument("--model", help="network or classical method (default: from --weights' card)")
    p.add_argument("--weights", help="safetensors (or torch state dict) weights")
    p.add_argument("--width", type=positive_float)
    p.add_argument("img1")
    p.add_argument("img2")
    p.add_argument("--out", help="write the flow as .flo (or .png KITTI, .pfm)")
    p.add_argument("--viz", help="write a colour-coded PNG")
    p.set_defaults(func=cmd_infer)

    p = sub.add_parser("eval", help="EPE of a flow method on a dataset")
    p.add_argument("--model")
    p.add_argument("--weights")
    p.add_argument("--width", type=positive_float)
    p.add_argument("--dataset", required=True, help="e.g. pairs:ROOT, chairs:ROOT:test, sintel:ROOT:clean, "
                   "gestures:ROOT:test (a generated gesture set's frames and exact flow)")
    p.add_argument("--limit", type=int, help="evaluate only the first N pairs")
    p.add_argument("--size", metavar="WxH", help="run the method on frames resized to WxH (its flow is resized back "
                   "to the ground truth's grid): the field a pipeline that computes flow at WxH sees")
    p.add_argument("--json", help="write results as JSON")
    p.add_argument("--quiet", action="store_true", help="no per-sample table")
    p.add_argument("--report", metavar="PREFIX", help="also write a Table III-style PREFIX.md and PREFIX.csv")
    p.set_defaults(func=cmd_eval)


def cmd_models(args) -> int:
    from miburi.flow.models import create_model, list_models, model_info
    from miburi.flow.profile import count_flops, count_params

    w, h = parse_size(args.size)
    rows = []
    for name in list_models():
        info = model_info(name)
        model = create_model(name, width=args.width)
        rows.append(
            {
                "model": name,
                "paper_name": info.paper_name,
                "width": args.width,
                "params": count_params(model),
                "paper_params": info.paper_params,
                "gflops": round(count_flops(model, height=h, width=w) / 1e9, 2),
                "size": f"{w}x{h}",
            }
        )
    if args.json:
        json.dump(rows, sys.stdout, indent=2)
        print()
        return 0
    print(f"{'model':<18} {'params':>9} {'paper':>8} {'GFLOPs@' + args.size:>16}   (width {args.width})")
    for r in rows:
        paper = f"{r['paper_params'] / 1e6:.1f}M" if r["paper_params"] else "-"
        print(f"{r['model']:<18} {r['params'] / 1e6:>8.2f}M {paper:>8} {r['gflops']:>16.2f}")
    return 0


def cmd_infer(args) -> int:
    import numpy as np

    from miburi.flow import io
    from miburi.flow.methods import estimate, load_method
    from miburi.flow.viz import flow_to_color

    check_out_file(args.out, "--out")
    check_out_file(args.viz, "--viz")
    method = load_method(args.model, weights=args.weights, width=args.width)
    im1, im2 = io.read_image(args.img1), io.read_image(args.img2)
    if im1.shape != im2.shape:
        raise MiburiError(f"{args.img2}: size {im2.shape[1]}x{im2.shape[0]} differs from {args.img1} ({im1.shape[1]}x{im1.shape[0]})")
    if min(im1.shape[:2]) < 32:  # below every network's coarsest level, and nothing DIS can track
        raise MiburiError(f"{args.img1}: {im1.shape[1]}x{im1.shape[0]} is too small for flow; images must be at least 32x32")
    t0 = time.perf_counter()
    flow = estimate(method, im1, im2)
    seconds = time.perf_counter() - t0
    if args.out:
        out = Path(args.out)
        if out.suffix == ".png":
            io.write_kitti_flow(out, flow)
        elif out.suffix == ".pfm":
            io.write_pfm(out, flow)
        else:
            io.write_flo(out, flow)
    if args.viz:
        io.write_image(args.viz, flow_to_color(flow))
    mag = np.hypot(*np.moveaxis(flow.astype(np.float64), -1, 0))  # float32 overflows where the flow is merely huge
    print(f"flow {flow.shape[1]}x{flow.shape[0]}  mean |flow| {mag.mean():.2f}px  max {mag.max():.2f}px  {seconds * 1000:.0f} ms")
    return 0


def with_gesture_data() -> None:
    """Let flow specs name a generated gesture set (`gestures:ROOT`): the CLI sits above both layers."""
    from miburi.flow.data.spec import register_kind
    from miburi.gesture.data.flowpairs import KIND

    register_kind(KIND)


def cmd_eval(args) -> int:
    from miburi.flow.data import parse_dataset_spec

    with_gesture_data()
    from miburi.flow.evaluate import evaluate, summarize
    from miburi.flow.methods import load_method
    from miburi.utils.atomic import atomic_write_text

    check_out_file(args.json, "--json")  # before the evaluation, not after it
    if args.report:
        for suffix in (".md", ".csv"):
            check_out_file(args.report + suffix, "--report")
    method = load_method(args.model, weights=args.weights, width=args.width)
    if args.size:
        from miburi.flow.resized import AtSize

        method = AtSize(method, parse_size(args.size))
    dataset = parse_dataset_spec(args.dataset)
    if len(dataset) == 0:
        raise MiburiError(f"{args.dataset}: no pairs found")
    results = evaluate(method, dataset, limit=args.limit)
    summary = summarize(results)
    name = getattr(method, "model_name", None) or args.model
    if not args.quiet:
        extra = sorted({k for r in results for k in r.regions})
        print(f"{'sample':<24} {'EPE':>8} " + " ".join(f"{k:>10}" for k in extra) + f" {'seconds':>8}")
        for r in results:
            cells = " ".join(f"{r.regions.get(k, float('nan')):>10.3f}" for k in extra)
            print(f"{r.name:<24} {r.epe:>8.3f} {cells} {r.seconds:>8.3f}")
    print(f"{name} on {args.dataset}: mean EPE {summary['mean_epe']:.3f} over {len(results)} pairs")
    if args.json:
        payload = {"model": name, "dataset": args.dataset, "size": args.size, **summary, "samples": [r.as_dict() for r in results]}
        atomic_write_text(args.json, json.dumps(payload, indent=2) + "\n")
    if args.report:
        from miburi.flow.report import eval_report, write_report

        paths = write_report(eval_report(method, args.model, args.dataset, summary, limit=args.limit), args.report)
        print(f"wrote {paths['md']} and {paths['csv']}")
    return 0
