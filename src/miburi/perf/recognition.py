"""Recognition runtime: seconds from a decoded clip (frames in memory) to its class, flow included.

The paper's claim is a pipeline >= 20x faster than TSN over TV-L1 at <= 0.5 s per 4 s clip; this
section measures each TSN pipeline (classical flow and the bench's networks) on the same rendered
gesture clip so the ratios are read off, never asserted. Runtime does not depend on the weights:
without a shipped model an untrained TSN of the shipped architecture is timed (and says so).
"""

from __future__ import annotations

import statistics
from pathlib import Path

import cv2
import numpy as np
import torch

from .sections import Context, Section
from .timing import measure

CLIP_SIZE = (640, 480)  # (W, H) of the decoded clip
CLIP_FRAMES = 120  # 4 s at 30 fps
CLIP_FPS = 30.0
CLASSICAL = ("dis-fast", "dis-medium", "dis-medium-novr", "dis-medium-s4", "tvl1")  # those also in the config's `classical` are timed
SLOW = "tvl1"  # ~3 min per clip on 2 cores: one run, none in quick mode
# the untrained stand-in for a missing shipped model: the shipped architecture's card
FLOW_SIZE = (320, 240)
POOL = 2
INPUT_SIZE = 112
SNIPPETS = 25
GOAL_SPEEDUP, GOAL_SECONDS = 20.0, 0.5


def untrained_card(method: str, *, width: float | None = None) -> dict:
    from miburi.gesture.layout import CLASSES

    flow = {"method": method, "size": list(FLOW_SIZE), "pool": POOL}
    if width is not None:
        flow["width"] = width
    return {"classes": list(CLASSES), "backbone": "small", "segments": 3, "length": 5, "input_size": INPUT_SIZE,
            "test_snippets": SNIPPETS, "flow": flow}


def bench_clip(size: tuple[int, int] | None = None, frames: int | None = None) -> np.ndarray:
    """A real generated gesture clip, (T,H,W,3) uint8 RGB, looped to exactly `frames` frames."""
    from miburi.gesture.synth.clip import ClipScene, ClipSpec

    size, frames = size or CLIP_SIZE, frames or CLIP_FRAMES
    scene = ClipScene(ClipSpec("follow-me", user=1, rep=1, seed=7, size=tuple(size), fps=CLIP_FPS))
    out = []
    for rgb, _ in scene.frames():
        out.append(rgb)
        if len(out) == frames:
            break
    return np.stack([out[i % len(out)] for i in range(frames)])


def plan(cfg) -> tuple[list[tuple[str, float | None]], list[str]]:
    """(flow methods to time as (name, width or None), notes on what is skipped and why)."""
    methods: list[tuple[str, float | None]] = []
    notes = []
    for name in CLASSICAL:
        if name not in cfg.classical:
            notes.append(f"TSN/{name} not timed: not in the bench's classical methods")
        elif name == SLOW and cfg.quick:
            notes.append(f"TSN/{name} skipped in quick mode (one clip takes minutes)")
        else:
            methods.append((name, None))
    # networks at the deployed width only: at width 1 a clip takes 4-16 s here and would eat the budget
    nets = [cfg.deployed] + ([] if cfg.quick else [n for n in cfg.models if n[1] == cfg.deployed[1]])
    # and every other network of the zoo at that width, timed once (seconds per clip each)
    nets += [] if cfg.quick else [n for n in cfg.zoo if n[1] == cfg.deployed[1]]
    methods += [(n, float(w)) for n, w in dict.fromkeys(nets)]
    methods.sort(key=lambda m: m[0] == SLOW)  # the slow one last: everything else is in by then
    return methods, notes


def _zoo_only(cfg) -> set[tuple[str, float]]:
    """Networks timed only because they are in the zoo (not the deployed or a focus network)."""
    return set(cfg.zoo) - set(cfg.models) - {cfg.deployed}


def _shipped() -> tuple[Path | None, dict | None, str | None]:
    """(folder, card, None) of the shipped TSN, or (None, None, why there is none usable)."""
    from miburi.assets import shipped_gesture_model
    from miburi.errors import MiburiError
    from miburi.gesture.tsn.modeldir import read_card

    d = shipped_gesture_model()
    if d is None:
        return None, None, "no shipped gesture model"
    if not (d / "card.json").is_file():
        return None, None, f"{d} is a window model, not a TSN"
    from miburi.gesture.tsn.fusion import is_fusion

    if is_fusion(d):  # its flow and TSN facts are its first member's; its own row times the whole fusion
        import json

        d = d / json.loads((d / "card.json").read_text())["members"][0]
    try:
        return d, read_card(d), None
    except MiburiError as exc:
        return None, None, str(exc)


def own_method(d: Path, card: dict) -> tuple[str, float | None]:
    """The flow the shipped TSN was trained on, as (name, width or None for a classical one)."""
    from miburi.flow.weights import read_card as flow_card

    flow = card["flow"]
    if not flow.get("weights"):
        return flow["method"], None
    width = flow_card(d / flow["weights"]).get("width", flow.get("width"))
    return flow["method"], float(width) if width is not None else 1.0


def _recognizer(name: str, width: float | None, shipped: tuple[Path | None, dict | None, str | None]):
    """(Recognizer, TSN kind, flow weights kind or None for classical flow) for TSN over `name`."""
    from miburi.flow.methods import load_method
    from miburi.gesture.tsn.model import TSN
    from miburi.gesture.tsn.modeldir import load_tsn
    from miburi.gesture.tsn.opening import open_recognizer
    from miburi.gesture.tsn.recognizer import Recognizer

    d, card, _ = shipped
    net = None if width is None else "untrained"
    if d is None:
        card = untrained_card(name, width=width)
        flow = load_method(name, weights=None, width=width, pool=POOL)
        return Recognizer(TSN(len(card["classes"]), backbone="small"), flow, card), "untrained", net
    from miburi.assets import shipped_gesture_model

    root = shipped_gesture_model()
    fused = root is not None and d != root  # d is the fusion's first member
    if own_method(d, card) == (name, width):  # the deployed pipeline, as shipped: every member scores
        return open_recognizer(root if fused else d), "shipped", None if width is None else "shipped"
    own = card["flow"]
    flow = load_method(name, weights=None, width=width, pool=int(own.get("pool") or 1))
    card = {**card, "flow": {**own, "method": name, "weights": None, **({"width": width} if width else {})}}
    return Recognizer(load_tsn(d, card), flow, card), "shipped member 0" if fused else "shipped", net


def _bninception(name: str, width: float | None, shipped):
    """The paper's backbone (224 px crops) over the same flow: the speed side of choosing the small one."""
    from miburi.gesture.tsn.model import TSN
    from miburi.gesture.tsn.recognizer import Recognizer

    rec, _, net = _recognizer(name, width, shipped)
    card = {**rec.card, "backbone": "bninception", "input_size": 224}
    tsn = TSN(len(card["classes"]), backbone="bninception", segments=int(card.get("segments", 3)),
              length=int(card["length"]))  # the shipped model's snippets: a length-10 model stacks 20 channels
    return Recognizer(tsn, rec.flow, card), "untrained", net


def _row(ctx: Context, clip: np.ndarray, name: str, width: float | None, shipped, backbone: str = "small") -> dict:
    cfg = ctx.config
    label = ("tsn" if backbone == "small" else f"tsn-{backbone}") + f"/{name}" + (f"@{width:g}" if width is not None else "")
    row = {"pipeline": label, "flow_method": name, "width": width, "clip": f"{clip.shape[2]}x{clip.shape[1]}",
           "frames": int(clip.shape[0]), "backbone": backbone}
    try:
        torch.manual_seed(cfg.seed)
        rec, tsn_kind, flow_weights = (_recognizer if backbone == "small" else _bninception)(name, width, shipped)
        row.update(tsn=tsn_kind, flow_weights=flow_weights, flow_size="x".join(map(str, rec.flow_size)),
                   pool=int(rec.card["flow"].get("pool") or 1), input_size=rec.input_size, snippets=rec.snippets,
                   length=rec.length, precision="bf16" if rec.bf16 else "fp32")
        timings: list[dict] = []

        def once():
            rec.predict(clip)
            timings.append(rec.last_timing)

        slow = name == SLOW
        single = slow or (name, width) in _zoo_only(cfg)  # one run: the clip costs seconds each
        warmup = 0 if single else min(cfg.warmup, 1)
        if slow:
            ctx.log(f"  {label}: one run, minutes on a small CPU ...")
        # a clip costs seconds: as many runs as fit in max_seconds, at least one (three in a full run
        # for the fast pipelines, whose spread matters)
        t = measure(once, warmup=warmup, repeats=1 if single else cfg.repeats, max_seconds=cfg.max_seconds,
                    min_repeats=1 if single or cfg.quick else 3)
    except Exception as exc:  # noqa: BLE001 - report the failing pipeline, keep timing the rest
        text = str(exc).strip()
        return {**row, "error": f"{type(exc).__name__}: {text.splitlines()[0][:200] if text else ''}"}
    timed = timings[warmup:]
    row.update(seconds_per_clip=round(t["ms_median"] / 1e3, 4), seconds_p95=round(t["ms_p95"] / 1e3, 4),
               runs=t["repeats"], warmup=warmup,
               **{f"{k}_s": round(statistics.median(x[k] for x in timed), 4) for k in ("resize", "flow", "tsn")})
    return row


def run(ctx: Context) -> list[dict]:
    methods, notes = plan(ctx.config)
    for note in notes:
        ctx.log(f"  {note}")
    shipped = _shipped()
    if shipped[0] is None:
        ctx.log(f"  {shipped[2]}: timing an untrained TSN (runtime does not depend on weights)")
    else:  # its own flow (and weights) is the deployed pipeline: always timed
        own = own_method(shipped[0], shipped[1])
        if own not in methods and not (own[0] == SLOW and ctx.config.quick):
            methods.insert(0, own)
    clip = bench_clip()
    rows = []
    jobs = [(name, width, "small") for name, width in methods]
    if not ctx.config.quick and methods:  # the paper's backbone over the deployed flow
        own = own_method(shipped[0], shipped[1]) if shipped[0] is not None else methods[0]
        at = methods.index(own) if own in methods else 0
        jobs.insert(at + 1, (methods[at][0], methods[at][1], "bninception"))
    for name, width, backbone in jobs:
        row = _row(ctx, clip, name, width, shipped, backbone)
        rows.append(row)
        ctx.log(f"  {row['pipeline']}: " + (f"{row['seconds_per_clip']:.3f} s per clip (flow {row['flow_s']:.3f} s, "
                                             f"TSN {row['tsn_s']:.3f} s)" if "error" not in row else row["error"]))
    base = next((r["seconds_per_clip"] for r in rows if r["flow_method"] == SLOW and "error" not in r), None)
    for r in rows:
        if base is not None and "error" not in r:
            r["speedup_vs_tvl1"] = round(base / r["seconds_per_clip"], 2)
    return rows


def markdown(rows: list[dict], ctx: Context) -> str:
    from .env import header

    lines = [("| pipeline | TSN | flow weights | flow size | pool | s per clip | s p95 | flow s | TSN s | resize s "
              "| vs TSN/TV-L1 | runs |"), "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['pipeline']} | {r.get('tsn', '–')} | failed: {r['error']} ||||||||||")
            continue
        speed = f"{r['speedup_vs_tvl1']:.1f}x" if "speedup_vs_tvl1" in r else "–"
        lines.append(f"| {r['pipeline']} | {r['tsn']} | {r['flow_weights'] or '–'} | {r['flow_size']} | {r['pool']} | {r['seconds_per_clip']:.3f} "
                     f"| {r['seconds_p95']:.3f} | {r['flow_s']:.3f} | {r['tsn_s']:.3f} | {r['resize_s']:.3f} | {speed} "
                     f"| {r['runs']} |")
    ok = [r for r in rows if "error" not in r]
    has_base = any("speedup_vs_tvl1" in r for r in ok)
    fast = [r for r in ok if r["seconds_per_clip"] <= GOAL_SECONDS and r["flow_method"] != SLOW]
    both = [r["pipeline"] for r in fast if r.get("speedup_vs_tvl1", 0) >= GOAL_SPEEDUP]
    first = ok[0] if ok else rows[0] if rows else {}
    text = [(f"\nOne clip: {first.get('frames', CLIP_FRAMES)} decoded {first.get('clip', '')} RGB frames in memory "
             f"(a rendered follow-me gesture) -> resize to the flow size, flow of every field the snippets use, "
             f"TSN over {first.get('snippets', SNIPPETS)} snippets (1 crop) -> class. Goal: >= {GOAL_SPEEDUP:g}x faster "
             f"than TSN over TV-L1 and <= {GOAL_SECONDS:g} s per clip.")]
    if has_base:
        text.append(f"Measured: {', '.join(both) or 'no pipeline'} meet(s) both.")
    else:
        text.append(f"Measured: {', '.join(r['pipeline'] for r in fast) or 'no pipeline'} within {GOAL_SECONDS:g} s; "
                    f"TSN/TV-L1 not measured, so no speed ratio.")
    _, notes = plan(ctx.config)
    if any(r.get("tsn") == "untrained" for r in ok):
        text.append("Untrained TSN rows (no shipped model, or a backbone it was not trained with): timing only, runtime does not depend on the weights.")
    if any(r.get("flow_weights") == "untrained" for r in ok):
        text.append("Untrained flow networks: timing only.")
    if any(r.get("runs") == 1 and r["flow_method"] != SLOW for r in ok):
        text.append("Rows with 1 run: zoo networks timed once, cold (no warm-up), to keep the bench short.")
    text += notes
    cfg = ctx.config
    precision = sorted({r["precision"] for r in ok}) or ["–"]
    return "\n".join(lines) + "\n" + "\n".join(text) + "\n\n" + header(
        ctx.env, precision="/".join(precision), repeats=f"{cfg.repeats} (max {cfg.max_seconds:g} s per row; TV-L1 once)",
        warm_up=min(cfg.warmup, 1), threads=torch.get_num_threads(), cv2_threads=cv2.getNumThreads())


SECTION = Section("recognition", "Recognition runtime (clip to class)", run, markdown)
