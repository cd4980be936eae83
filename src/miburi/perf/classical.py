"""Classical flow (OpenCV) at the same sizes: the baselines a learned network must beat on speed."""

from __future__ import annotations

import cv2

from miburi.flow.classical import create_classical

from .inputs import bench_pair
from .sections import Context, Section
from .timing import measure


def run(ctx: Context) -> list[dict]:
    cfg = ctx.config
    rows = []
    for name in cfg.classical:
        method = create_classical(name)
        for w, h in cfg.classical_sizes or cfg.sizes:
            x1, x2 = bench_pair(w, h, cfg.seed)
            t = measure(lambda: method(x1, x2), warmup=min(cfg.warmup, 1), repeats=cfg.repeats,
                        max_seconds=cfg.max_seconds)
            rows.append({"method": name, "size": f"{w}x{h}", "precision": "fp32", "backend": "opencv",
                         "ms_median": round(t["ms_median"], 2), "ms_p95": round(t["ms_p95"], 2),
                         "fps": round(t["fps"], 2), "repeats": t["repeats"], "warmup": t["warmup"]})
            ctx.log(f"  {name} {w}x{h}: {t['ms_median']:.1f} ms")
    return rows


def markdown(rows: list[dict], ctx: Context) -> str:
    from .env import header

    lines = ["| method | size | ms median | ms p95 | fps | runs |", "|---|---|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['method']} | {r['size']} | {r['ms_median']:.1f} | {r['ms_p95']:.1f} | {r['fps']:.1f} | {r['repeats']} |")
    cfg = ctx.config
    return "\n".join(lines) + "\n\n" + header(
        ctx.env, opencv=cv2.__version__, cv2_threads=cv2.getNumThreads(), precision="fp32 (OpenCV, grey uint8 in)",
        repeats=f"{cfg.repeats} (max {cfg.max_seconds:g} s per row)", warm_up=min(cfg.warmup, 1))


SECTION = Section("classical", "Classical flow (OpenCV)", run, markdown)
