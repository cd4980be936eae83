"""`miburi demo`: the main job on its embedded default (the README's first command).

Renders a person no model has seen doing a scripted series of gestures (with a passer-by in
between), streams the video through `miburi run` in real time with the shipped model, hands
the commands to the robot-side dispatcher, and reports what was commanded against the script,
the delay and the throughput. Writes the scene, the annotated view (mp4) and the command log.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from miburi.errors import MiburiError
from miburi.utils.outputs import check_out_dir

SCRIPT = "follow-me,none:distractor,stop-follow-me,bring-food,on-the-left,yes"


def register(sub) -> None:
    p = sub.add_parser("demo", help="run the main job on its embedded default", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="out/demo", help="folder for the videos and the command log (default out/demo)")
    p.add_argument("--script", default=SCRIPT, help=f"comma-separated gestures, none[:kind] for a non-gesture "
                                                    f"(default {SCRIPT})")
    p.add_argument("--seed", type=int, default=2026, help="generator seed of the person (default 2026: unseen)")
    p.add_argument("--user", type=int, default=1, help="user of that seed (default 1)")
    p.add_argument("--size", default="640x480", help="camera frame size WxH (default 640x480)")
    p.add_argument("--model", metavar="DIR", help="gesture model folder (default: the shipped one)")
    p.add_argument("--fast", action="store_true", help="stream as fast as possible instead of in real time")
    p.add_argument("--no-save", action="store_true", help="do not write the annotated video")
    p.add_argument("--threads", type=int, metavar="N", help="torch threads (default: torch's choice)")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args) -> int:
    from miburi.assets import shipped_gesture_model
    from miburi.cli.flow import parse_size
    from miburi.gesture.synth.sequence import parse_script, render_sequence
    from miburi.live.score import score
    from miburi.live.stats import Stats
    from miburi.robot.app import DEMO_SPOTTING, LiveConfig, run_live
    from miburi.robot.dispatcher import Dispatcher
    from miburi.robot.sinks import DispatcherSink

    check_out_dir(args.out)  # before a scene is rendered into it
    if args.model is None and shipped_gesture_model() is None:
        from miburi.cli.flow_demo import cmd_demo as flow_demo

        print("no shipped gesture model (models/gesture); showing the flow demo instead", file=sys.stderr)
        args.size, args.seed, args.out = "512x384", 2024, str(Path(args.out) / "flow")
        return flow_demo(args)
    if args.model is not None:  # before the scene is rendered: a wrong folder should not cost a render
        from miburi.live.recognizer import check_model_dir

        check_model_dir(args.model)
    size = parse_size(args.size)
    try:
        script = parse_script(args.script)
    except ValueError as exc:
        raise MiburiError(f"--script: {exc}") from None
    out = Path(args.out)
    scene = out / "scene.mp4"
    t0 = time.perf_counter()
    print(f"rendering {len(script)} actions of user {args.user} of seed {args.seed} (no model has seen them) "
          f"at {size[0]}x{size[1]} ...", flush=True)
    timeline = render_sequence(script, scene, seed=args.seed, user=args.user, size=size)
    print(f"  {scene} ({timeline[-1].end:.1f} s of action) in {time.perf_counter() - t0:.1f} s", flush=True)

    cfg = LiveConfig(source=str(scene), sinks=[f"jsonl:{out / 'commands.jsonl'}"], realtime=not args.fast,
                     save=None if args.no_save else str(out / "annotated.mp4"), model=args.model,
                     threads=args.threads, **DEMO_SPOTTING)
    run_argv = ["run", *cfg.flags()]
    (out / "commands.jsonl").unlink(missing_ok=True)

    def say(sentence: str, message: dict) -> None:
        print(f"  {message['t']:6.2f}s  person: {message['gesture']:<15} robot: {sentence}", flush=True)

    robot = DispatcherSink(Dispatcher(), say=say)
    stats = Stats(on_event=lambda m: print(f"miburi: {m}", file=sys.stderr, flush=True))
    print(f"streaming it through `miburi {' '.join(run_argv)}`{'' if args.fast else ' in real time'}:", flush=True)
    t1 = time.perf_counter()
    status = run_live(cfg, extra_sinks=[robot], stats=stats)
    wall = time.perf_counter() - t1
    outcomes, stray = score(timeline, robot.messages, lookback=cfg.window)
    snap = stats.snapshot()
    streamed = stats.streaming()
    _report(outcomes, stray, robot.messages, snap, wall, streamed)
    report = {"script": [vars(s) for s in timeline], "commands": robot.messages,
              "outcomes": [dict(vars(o), verdict=o.verdict) for o in outcomes], "stray": stray,
              "stats": snap, "stream_seconds": wall,
              "streaming": dict(zip(("frames", "seconds", "cpu_seconds"), streamed or ()))}
    (out / "report.json").write_text(json.dumps(report, indent=2, default=str) + "\n")
    print(f"wrote {scene}, {out / 'commands.jsonl'}, {out / 'report.json'}"
          + ("" if args.no_save else f", {out / 'annotated.mp4'}"))
    return status


def _report(outcomes, stray, messages, snap, wall: float, streamed) -> None:
    import numpy as np

    print("\nscript vs commands:")
    print(f"  {'scripted':<16} {'at':>11}  {'commanded':<24} {'delay':>6}  verdict")
    for o in outcomes:
        delay = f"{o.delay:5.2f}s" if o.delay is not None else "     -"
        print(f"  {o.expected:<16} {o.start:5.1f}-{o.end:4.1f}s  {', '.join(o.got) or '-':<24} {delay:>6}  {o.verdict}")
    for m in stray:
        print(f"  {'(nothing)':<16} {m['window'][0]:5.1f}-{m['window'][1]:4.1f}s  {m['gesture']:<24}      -  stray command")
    ok = sum(o.correct for o in outcomes)
    print(f"  {ok}/{len(outcomes)} scripted actions handled correctly, {len(stray)} stray commands")
    lat = [m["latency_ms"] for m in messages]
    timing = ", ".join(f"{k} {v['median_ms']:.1f} ms" for k, v in snap["stages"].items())
    if streamed is not None:  # first to last frame, as `miburi bench --sections live`: start-up is not streaming
        frames, seconds, cpu = streamed
        print(f"throughput: {frames} frames in {seconds:.1f} s of streaming = {(frames - 1) / seconds:.1f} fps sustained, "
              f"{cpu / seconds:.2f} cores ({wall:.1f} s with start-up); per stage (median): {timing}")
    if lat:
        print(f"latency from a gesture's end (as spotted) to its command: p50 {np.median(lat):.0f} ms, "
              f"p95 {np.percentile(lat, 95):.0f} ms")
    dropped = {k: v for k, v in snap["counts"].items() if "drop" in k or "skip" in k}
    if dropped:
        print(f"dropped/skipped: {dropped}")
