"""The live pipeline as `miburi run` runs it: sustained fps on camera-sized input, latency from a
gesture's end to its command, and how much of the CPU that takes.

A rendered scripted scene is streamed in real time (as a camera would deliver it) through
`miburi.robot.app.run_live` (what `miburi run` runs), so what is measured is the shipped command
path, sinks included. The
clock starts at the first frame: model loading and opening the source are reported apart.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import torch

from miburi.live.stats import Stats

from .sections import Context, Section
from .timing import percentile

SIZE = (640, 480)  # (W, H) of the camera frames
SCRIPT = "follow-me,none:distractor,stop-follow-me,bring-food,on-the-left,yes"  # `miburi demo`'s
QUICK_SCRIPT = "follow-me,yes"
FPS = 30.0
SEED, USER = 7, 1
FLOW_METHOD = "dis-medium"  # of the untrained stand-in for a missing shipped model


def _model_dir(tmp: Path) -> tuple[Path, str]:
    from miburi.assets import shipped_gesture_model

    shipped = shipped_gesture_model()
    if shipped is not None:
        return shipped, "shipped"
    from miburi.gesture.tsn.model import TSN
    from miburi.gesture.tsn.modeldir import save_model_dir

    from .recognition import untrained_card

    card = untrained_card(FLOW_METHOD)
    torch.manual_seed(0)
    tsn = TSN(len(card["classes"]), backbone=card["backbone"], segments=card["segments"], length=card["length"])
    save_model_dir(tmp / "model", tsn, card)
    return tmp / "model", "untrained"


def run(ctx: Context) -> dict:
    from miburi.gesture.synth.sequence import parse_script, render_sequence
    from miburi.live.score import score
    from miburi.robot.app import DEMO_SPOTTING, LiveConfig, run_live  # `miburi demo`'s spotting
    from miburi.robot.dispatcher import Dispatcher
    from miburi.robot.sinks import DispatcherSink

    script = QUICK_SCRIPT if ctx.config.quick else SCRIPT
    with tempfile.TemporaryDirectory(prefix="miburi-bench-live-") as tmp:
        tmp = Path(tmp)
        scene = tmp / "scene.mp4"
        t0 = time.perf_counter()
        timeline = render_sequence(parse_script(script), scene, seed=SEED, user=USER, size=SIZE, fps=FPS)
        ctx.log(f"  rendered {script} at {SIZE[0]}x{SIZE[1]} in {time.perf_counter() - t0:.1f} s")
        model, kind = _model_dir(tmp)
        threads = torch.get_num_threads()
        args = LiveConfig(source=str(scene), realtime=True, model=str(model), threads=threads, **DEMO_SPOTTING)
        sink = DispatcherSink(Dispatcher())
        stats = Stats(on_event=lambda m: ctx.log(f"  live: {m}"))
        start = time.perf_counter()
        run_live(args, extra_sinks=[sink], stats=stats)
        total = time.perf_counter() - start
    snap = stats.snapshot()
    streamed = stats.streaming()
    if streamed is None:
        from miburi.errors import MiburiError

        raise MiburiError(f"live bench: the pipeline processed {snap['counts'].get('frames', 0)} frame(s) of "
                          f"{scene.name}; nothing to time")
    frames, wall, cpu = streamed
    lat = sorted(float(m["latency_ms"]) for m in sink.messages)
    outcomes, stray = score(timeline, sink.messages, lookback=args.window)
    cores = int(ctx.env.get("cores") or 1)
    result = {
        "model": kind, "script": script, "size": f"{SIZE[0]}x{SIZE[1]}", "source_fps": FPS, "realtime": True,
        "frames": frames, "seconds": round(wall, 3), "fps": round((frames - 1) / wall, 2),
        "setup_s": round(stats.first_frame[0] - start, 3), "run_seconds": round(total, 3),
        "commands": len(sink.messages), "latencies_ms": lat,
        "latency_ms_p50": round(statistics.median(lat), 1) if lat else None,
        "latency_ms_p95": round(percentile(lat, 0.95), 1) if lat else None,
        "cpu_seconds": round(cpu, 3), "cpu_cores_used": round(cpu / wall, 3),
        "cpu_share_of_all": round(cpu / wall / cores, 3), "cores": cores, "threads": threads,
        "stage_ms": {k: round(v["median_ms"], 2) for k, v in snap["stages"].items()},
        "stage_ms_p95": {k: round(v["p95_ms"], 2) for k, v in snap["stages"].items()},
        "scripted": len(outcomes), "correct": sum(o.correct for o in outcomes), "stray": len(stray),
        "counts": {k: v for k, v in snap["counts"].items() if k != "frames"},
    }
    ctx.log(f"  {result['fps']:.1f} fps, {result['commands']} commands, {result['cpu_cores_used']:.2f} cores")
    return result


def markdown(r: dict, ctx: Context) -> str:
    from .env import header

    def ms(v):
        return "not measured" if v is None else f"{v:.0f} ms"

    stages = ", ".join(f"{k} {v:.1f}" for k, v in r["stage_ms"].items())
    drops = {k: v for k, v in r["counts"].items() if "drop" in k or "skip" in k or "unpaired" in k}
    lines = ["| fps (sustained) | latency p50 | latency p95 | commands | CPU (cores) | CPU (of all) | frames | s |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|",
             (f"| {r['fps']:.1f} | {ms(r['latency_ms_p50'])} | {ms(r['latency_ms_p95'])} | {r['commands']} "
              f"| {r['cpu_cores_used']:.2f} | {r['cpu_share_of_all']:.0%} | {r['frames']} | {r['seconds']:.1f} |")]
    notes = [f"\n`miburi run --realtime` on a rendered {r['size']} scene ({r['script']}, {r['source_fps']:g} fps source: "
             f"fps cannot exceed it), {r['model']} model; commands to the in-process robot. Clock from the first frame "
             f"(start-up {r['setup_s']:.1f} s apart). Latency: wall time from a gesture's end (as spotted) to its "
             f"command, over {r['commands']} command(s)"
             + ("; none came (an untrained model need not command anything)" if not r["commands"] else "")
             + f". CPU: process CPU time / wall time. Per-stage median ms: {stages}."
             f" Script: {r['correct']}/{r['scripted']} handled correctly, {r['stray']} stray."]
    if drops:
        notes.append("Dropped/skipped: " + ", ".join(f"{k} {v}" for k, v in sorted(drops.items())) + ".")
    return "\n".join(lines) + "\n" + " ".join(notes) + "\n\n" + header(ctx.env, threads=r["threads"])


SECTION = Section("live", "Live pipeline (camera-sized input to robot command)", run, markdown)
