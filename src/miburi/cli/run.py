"""`miburi run`: the main job — a camera (or file, folder, ROS topic) in, robot commands out.

    miburi run --source camera:0 --sink ros:/miburi/command --model models/gesture
    miburi run --source clip.mp4 --realtime --sink stdout --stats

Flow runs once per frame pair at the model's flow size, a recogniser classifies the last
`--window` s every `--hop` s, and the spotter turns that into one command per gesture (see
miburi.live.decisions). Problems with the source or ROS are reported on stderr and survived.
"""

from __future__ import annotations

import sys
import threading

from miburi.errors import MiburiError


def register(sub) -> None:
    p = sub.add_parser("run", help="recognise gestures live and send robot commands",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--source", required=True, help="video file, image folder, camera:N, /dev/videoN, rtsp://..., ros:/topic")
    p.add_argument("--sink", action="append", metavar="SINK",
                   help="stdout (default), jsonl:FILE, ros:/topic (ROS 1), ros2:/topic; repeatable")
    p.add_argument("--model", metavar="DIR", help="gesture model folder (TSN card.json, or recognizer.json)")
    p.add_argument("--flow", metavar="METHOD", help="flow method (default: the model's own, else dis-fast)")
    p.add_argument("--flow-weights", metavar="F", help="weights (.safetensors) for a flow network")
    p.add_argument("--commands", metavar="F.yaml", help="gesture -> command map (default: the shipped one)")
    p.add_argument("--max-latency", type=float, default=2.0, metavar="S",
                   help="drop a command that would arrive more than S s after the gesture ended (default 2)")
    p.add_argument("--stats", action="store_true", help="print stage timings and drop counts to stderr")
    p.add_argument("--realtime", action="store_true", help="pace a file at its fps, as a camera")
    g = p.add_argument_group("recognition")
    g.add_argument("--window", type=float, default=4.0, metavar="S", help="seconds of flow per recognition (4)")
    g.add_argument("--hop", type=float, default=0.25, metavar="S", help="seconds between recognitions (0.25)")
    g.add_argument("--snippets", type=int, metavar="N",
                   help="snippets per window (default: the model's, 25 for a TSN; fewer is faster)")
    g.add_argument("--threshold", type=float, default=0.5, help="probability that starts a class (0.5)")
    g.add_argument("--release", type=float, default=0.35, help="probability below which it stops (0.35)")
    g.add_argument("--cooldown", type=float, default=1.0, metavar="S",
                   help="ignore a gesture starting < S s after the last commanded one ended (1.0)")
    g.add_argument("--energy-on", type=float, default=6.0,
                   help="least motion (px/s at 160 px wide) that opens a gesture; also >= 1.5x the noise floor (6)")
    g.add_argument("--energy-off", type=float, default=4.0, help="motion below which a gesture may end (4)")
    g.add_argument("--hold", type=float, default=0.4, metavar="S", help="stillness that ends a gesture (0.4)")
    g.add_argument("--no-gate", action="store_true",
                   help="spot gestures from the classifier alone (no motion gate; recognises every hop)")
    s = p.add_argument_group("source and output")
    s.add_argument("--timeout", type=float, default=2.0, metavar="S", help="a live source silent this long is reopened (2)")
    s.add_argument("--fps", type=float, default=30.0, help="frame rate of an image folder (30)")
    s.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    s.add_argument("--max-frames", type=int, metavar="N", help="stop after N frames")
    s.add_argument("--node", default="miburi", help="ROS node name (default miburi)")
    s.add_argument("--latch", action="store_true", help="latch the ROS command topic")
    s.add_argument("--queue-size", type=int, default=10, help="ROS publisher queue size (10)")
    s.add_argument("--threads", type=int, metavar="N", help="torch threads (default: torch's choice)")
    s.add_argument("--show", nargs="?", type=int, const=8765, metavar="PORT",
                   help="serve the annotated live view on http://127.0.0.1:PORT/ (default port 8765)")
    s.add_argument("--save", metavar="F.mp4", help="write the annotated view of every frame to F.mp4")
    s.add_argument("-v", "--verbose", action="store_true", help="also report rejected / suppressed gestures")
    p.set_defaults(func=cmd_run)


def _log(msg: str) -> None:
    print(f"miburi: {msg}", file=sys.stderr, flush=True)


def _model_dir(arg: str | None) -> str:
    from miburi.assets import shipped_gesture_model

    found = arg or shipped_gesture_model()
    if found is None:
        raise MiburiError("no gesture model: pass --model DIR (from `miburi gesture train`, or an exported window model)")
    return str(found)


def _flow(args, recognizer):
    from miburi.flow.methods import load_method

    if args.flow or args.flow_weights:
        if recognizer.flow is not None:
            _log("note: --flow replaces the flow method the model was trained with")
        return load_method(args.flow, weights=args.flow_weights)
    return recognizer.flow if recognizer.flow is not None else load_method("dis-fast")


def cmd_run(args, *, extra_sinks=(), stats=None) -> int:
    """`extra_sinks`: more command sinks (objects with send/close) beside --sink's, e.g. the
    demo's in-process robot; `stats`: a Stats to fill, for callers that report it."""
    import torch

    from miburi.live.decisions import DecisionConfig, Spotter
    from miburi.live.gate import GateConfig
    from miburi.live.pipeline import Pipeline, PipelineConfig
    from miburi.live.recognizer import load_recognizer
    from miburi.live.sources import open_source
    from miburi.live.stats import Stats
    from miburi.robot.commands import load_commands
    from miburi.robot.sinks import command_message, open_sink

    for name in ("window", "hop", "timeout", "fps", "max_latency"):
        if getattr(args, name) <= 0:
            raise MiburiError(f"--{name.replace('_', '-')} must be > 0, got {getattr(args, name)}")
    if args.threads:
        torch.set_num_threads(args.threads)
    stats = stats if stats is not None else Stats(on_event=_log)
    commands = load_commands(args.commands)
    if args.snippets is not None and args.snippets < 1:
        raise MiburiError(f"--snippets must be >= 1, got {args.snippets}")
    recognizer = load_recognizer(_model_dir(args.model), **({"snippets": args.snippets} if args.snippets else {}))
    flow = _flow(args, recognizer)
    motion = GateConfig(energy_on=args.energy_on, energy_off=args.energy_off, hold=args.hold,
                        max_gesture=2 * args.window)
    # without the gate a gesture stays in the trailing window for `window` s: cool down that long
    cooldown = max(args.cooldown, args.window) if args.no_gate else args.cooldown
    cfg = DecisionConfig(threshold=args.threshold, release=args.release, cooldown=cooldown,
                         max_latency=args.max_latency, gate=not args.no_gate, motion=motion)
    spotter = Spotter(recognizer.classes, cfg)
    sinks: list = []
    closers: list = []
    try:
        for spec in args.sink or ([] if extra_sinks else ["stdout"]):
            sinks.append(open_sink(spec, node=args.node, latch=args.latch, queue_size=args.queue_size,
                                   log=_log, stats=stats))
        sinks += list(extra_sinks)
        stream = open_source(args.source, realtime=args.realtime, timeout=args.timeout, fps=args.fps, stats=stats)
        seq = [0]
        view = _views(args, recognizer, stats, stream, closers)

        def on_decision(d) -> None:
            if view is not None:
                view[0].on_decision(d)
            if d.kind != "command":
                if args.verbose:
                    _log(f"{d.kind}: {d.gesture or '-'} {d.confidence:.2f} [{d.start:.2f}-{d.end:.2f}s] {d.reason}")
                return
            command = commands.get(d.gesture)
            if command is None:
                stats.count("unmapped")
                if args.verbose:
                    _log(f"{d.gesture}: no command in {commands.source}")
                return
            message = command_message(d, command, seq=seq[0], source=args.source)
            seq[0] += 1
            for sink in sinks:
                sink.send(message)

        pipeline = Pipeline(stream, flow, recognizer, spotter, stats=stats, on_decision=on_decision,
                            on_frame=view[1] if view else None, on_probs=view[0].on_probs if view else None,
                            config=PipelineConfig(window=args.window, hop=args.hop, max_frames=args.max_frames,
                                                  duration=args.duration))
        ticker = _Ticker(stats) if args.stats else None
        try:
            pipeline.run()
        except KeyboardInterrupt:
            pipeline.stop()
            _log("interrupted")
        finally:
            if ticker is not None:
                ticker.stop()
    finally:
        for thing in sinks + closers:
            thing.close()
    if args.stats:
        print(f"miburi: stats: {stats.format()}", file=sys.stderr)
    return 0


def _views(args, recognizer, stats, stream, closers):
    """(ViewState, on_frame) for --show / --save, or None."""
    if args.show is None and not args.save:
        return None
    from miburi.live.view import ViewState

    state = ViewState(recognizer.classes, stats=stats)
    on_frame = state.on_frame
    if args.save:
        from miburi.live.recorder import Recorder

        recorder = Recorder(args.save, state, fps=lambda: stream.fps or args.fps)
        closers.append(recorder)
        on_frame = recorder.on_frame
    if args.show is not None:
        from miburi.live.webview import WebView

        try:
            web = WebView(state, port=args.show)
        except OSError as exc:
            raise MiburiError(f"--show {args.show}: cannot serve on 127.0.0.1 ({exc.strerror or exc})") from None
        closers.append(web)
        _log(f"live view at {web.url}")
    return state, on_frame


class _Ticker:
    """--stats: one line of timings and counts every `every` s on stderr."""

    def __init__(self, stats, every: float = 2.0) -> None:
        self.stats, self._stop = stats, threading.Event()
        self._thread = threading.Thread(target=self._run, args=(every,), daemon=True)
        self._thread.start()

    def _run(self, every: float) -> None:
        while not self._stop.wait(every):
            print(f"miburi: stats: {self.stats.format()}", file=sys.stderr, flush=True)

    def stop(self) -> None:
        self._stop.set()
