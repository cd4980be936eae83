"""`miburi flow demo`: flow networks vs classical methods on a generated pair with exact ground truth."""

from __future__ import annotations

import time

from miburi.utils.outputs import check_out_dir


def register(sub) -> None:
    p = sub.add_parser("demo", help="flow of every kind on a generated pair with exact ground truth")
    p.add_argument("--out", default="out/flow_demo", help="folder for the pictures (default out/flow_demo)")
    p.add_argument("--seed", type=int, default=2024)
    p.add_argument("--size", default="512x384", help="WxH of the generated pair")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args) -> int:
    """Flow on a freshly generated pair with exact ground truth: network vs classical methods."""
    import numpy as np

    from miburi.assets import shipped_flow_weights
    from miburi.cli.flow import parse_size
    from miburi.flow import io
    from miburi.flow.data.synth_render import pair_rng, render_pair
    from miburi.flow.methods import estimate, load_method
    from miburi.flow.viz import flow_to_color

    w, h = parse_size(args.size)
    out = check_out_dir(args.out)
    pair = render_pair(pair_rng(args.seed, 0), width=w, height=h)
    io.write_image(out / "frame1.png", pair.img1)
    io.write_image(out / "frame2.png", pair.img2)
    scale = float(np.percentile(np.linalg.norm(pair.flow, axis=-1), 99)) or 1.0
    tiles = [pair.img1, flow_to_color(pair.flow, max_flow=scale)]
    io.write_image(out / "flow_gt.png", tiles[1])
    weights = shipped_flow_weights()
    methods = [(None, str(weights))] if weights else [("flownets", None)]
    methods += [("dis-medium", None), ("tvl1", None), ("zero", None)]
    print(f"pair {w}x{h} (seed {args.seed}), ground-truth |flow| p99 {scale:.1f}px -> {out}/")
    print(f"{'method':<28} {'EPE px':>8} {'ms':>8}")
    for name, wts in methods:
        method = load_method(name, weights=wts)
        label = getattr(method, "model_name", name) + ("" if wts or name != "flownets" else " (untrained)")
        estimate(method, pair.img1, pair.img2)  # warm-up
        t0 = time.perf_counter()
        flow = estimate(method, pair.img1, pair.img2)
        ms = (time.perf_counter() - t0) * 1000
        epe = float(np.linalg.norm(flow - pair.flow, axis=-1).mean())
        colour = flow_to_color(flow, max_flow=scale)
        io.write_image(out / f"flow_{label.split()[0]}.png", colour)
        tiles.append(colour)
        print(f"{label:<28} {epe:>8.2f} {ms:>8.0f}")
    io.write_image(out / "overview.png", np.concatenate(tiles, axis=1))
    print(f"wrote {out}/overview.png (frame 1, ground truth, then each method)")
    return 0
