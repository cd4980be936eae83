"""`miburi export onnx`: a flow network as an ONNX file, checked against PyTorch before it is written."""

from __future__ import annotations

from miburi.errors import MiburiError
from miburi.utils.outputs import check_out_file


def register(sub) -> None:
    p = sub.add_parser("export", help="export a flow network for other runtimes")
    fmt = p.add_subparsers(dest="format", metavar="FORMAT")
    p.set_defaults(func=lambda args, _p=p: (_p.print_help(), 2)[1])
    o = fmt.add_parser("onnx", help="ONNX (fp32, static input size), verified in onnxruntime",
                       description="Exports img1, img2 (1,3,H,W) RGB in [0,1] -> flow (1,2,H,W) pixels. The file is "
                                   "written only if onnxruntime matches PyTorch within --tolerance.")
    o.add_argument("--model", help="network name (default: from --weights' model card)")
    o.add_argument("--weights", help="safetensors weights (with their .json card)")
    o.add_argument("--width", type=float, help="channel width (default: from the card, else 1.0)")
    o.add_argument("--size", required=True, help="input WxH, e.g. 320x240 (the graph is fixed to it)")
    o.add_argument("--out", required=True, help="output .onnx file")
    o.add_argument("--opset", type=int, default=18, help="ONNX opset (default 18)")
    o.add_argument("--tolerance", type=float, default=1e-3,
                   help="max relative difference to PyTorch fp32 allowed (default 1e-3)")
    o.set_defaults(func=cmd_onnx)


def cmd_onnx(args) -> int:
    from miburi.cli.flow import parse_size
    from miburi.flow import classical
    from miburi.flow.methods import load_method
    from miburi.flow.onnx_export import export_onnx

    w, h = parse_size(args.size)
    if args.model and args.model.lower() in classical.list_classical():
        raise MiburiError(f"{args.model!r} is a classical (OpenCV) method: only networks export to ONNX")
    if not args.out.endswith(".onnx"):
        raise MiburiError(f"--out {args.out}: expected a .onnx file name")
    check_out_file(args.out)
    if not args.tolerance > 0:
        raise MiburiError(f"--tolerance must be > 0, got {args.tolerance}")
    model = load_method(args.model, weights=args.weights, width=args.width)
    r = export_onnx(model, args.out, height=h, width=w, opset=args.opset, tolerance=args.tolerance)
    name = getattr(model, "model_name", args.model)
    print(f"wrote {r['path']} ({r['bytes'] / 1e6:.1f} MB, opset {r['opset']}, {name}@{model.width:g}, "
          f"inputs {','.join(r['inputs'])} 1x3x{h}x{w} -> flow 1x2x{h}x{w}) in {r['export_s']:.1f} s")
    print(f"onnxruntime vs PyTorch fp32 on a random pair: max relative difference {r['max_rel_diff']:.2e} "
          f"(tolerance {args.tolerance:g})")
    if r["prior"]:
        print(f"the graph is the network that refines {r['prior']}: give it img1, img2 warped back by {r['prior']}'s "
              f"flow (OpenCV) and that flow / 20 with the brightness error, then add the flow to its output "
              f"(miburi.flow.models.prior.ClassicalPrior computes the inputs)")
    return 0
