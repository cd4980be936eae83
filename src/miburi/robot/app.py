"""The live application: a source in, one command per gesture out to every sink.

`miburi run`, `miburi demo` and the live bench all run this, so what the bench measures is the
shipped path. `LiveConfig` holds every setting (the CLI maps its flags onto it one to one and
it checks itself); `run_live` wires source, flow, recogniser, spotter, command map, sinks and
views, and closes all of them whatever happens. Problems with the source or ROS are reported on
stderr and survived.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import signal
import sys
import threading
from dataclasses import dataclass

from miburi.errors import MiburiError

# Classifier spotting for generated scenes: the rooms have passers-by and moving objects behind
# the person in a quarter of the clips, which a motion gate cannot tell from a gesture
# (docs/results.md). `miburi demo` and the live bench use it; the threshold and release come from
# the model's card, chosen for this mode on validation scenes (bench/spotting_study.py --tune).
DEMO_SPOTTING = {"no_gate": True, "window": 3.0, "snippets": 10}
DEFAULT_THRESHOLD, DEFAULT_RELEASE = 0.5, 0.35


@dataclass
class LiveConfig:
    source: str
    sinks: list[str] | None = None  # stdout, jsonl:FILE, bag:FILE, ros:/topic, ros2:/topic; None: stdout
    model: str | None = None  # model folder; None: the shipped one
    flow: str | None = None
    flow_weights: str | None = None
    commands: str | None = None
    max_latency: float = 2.0
    stats: bool = False
    realtime: bool = False
    window: float = 4.0
    hop: float = 0.25
    snippets: int | None = None
    threshold: float | None = None  # None: the model card's for this spotting mode, else DEFAULT_THRESHOLD
    release: float | None = None
    cooldown: float = 1.0
    energy_on: float = 6.0
    energy_off: float = 4.0
    hold: float = 0.4
    no_gate: bool = False
    timeout: float = 2.0
    fps: float = 30.0
    duration: float | None = None
    max_frames: int | None = None
    node: str = "miburi"
    latch: bool = False
    queue_size: int = 10
    threads: int | None = None
    show: int | None = None
    save: str | None = None
    verbose: bool = False

    def flags(self) -> list[str]:
        """The `miburi run` flags that give this config (to show or rerun it; the CLI maps flags
        to fields one to one, `sinks` being the repeated `--sink`)."""
        out = ["--source", self.source]
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "source" or value == f.default:
                continue
            flag = "--" + ("sink" if f.name == "sinks" else f.name.replace("_", "-"))
            if value is True:
                out.append(flag)
            else:
                out += [x for v in (value if isinstance(value, list) else [value]) for x in (flag, str(v))]
        return out

    def __post_init__(self) -> None:
        for name in ("window", "hop", "timeout", "fps", "max_latency"):
            if not getattr(self, name) > 0:  # NaN too
                raise MiburiError(f"--{name.replace('_', '-')} must be > 0, got {getattr(self, name)}")
        for name in ("window", "hop", "timeout", "fps"):  # a max latency of inf is "never stale"; these have no inf
            if not math.isfinite(getattr(self, name)):
                raise MiburiError(f"--{name.replace('_', '-')} must be a finite number, got {getattr(self, name)}")
        for name in ("cooldown", "energy_on", "energy_off", "hold"):
            if not 0 <= getattr(self, name) < math.inf:  # NaN fails every comparison
                raise MiburiError(f"--{name.replace('_', '-')} must be a finite number >= 0, got {getattr(self, name)}")
        for name in ("threads", "max_frames", "queue_size"):
            if getattr(self, name) is not None and getattr(self, name) < 1:
                raise MiburiError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(self, name)}")
        if self.show is not None and not 0 <= self.show <= 65535:
            raise MiburiError(f"--show is a TCP port (0-65535), got {self.show}")
        if self.duration is not None and not self.duration > 0:
            raise MiburiError(f"--duration must be > 0, got {self.duration}")
        if self.snippets is not None and self.snippets < 1:
            raise MiburiError(f"--snippets must be >= 1, got {self.snippets}")
        for name in ("threshold", "release"):
            v = getattr(self, name)
            if v is not None and not 0.0 < v <= 1.0:
                raise MiburiError(f"--{name} is a probability in (0, 1], got {v}")
        if self.save:
            from miburi.live.recorder import check_save

            check_save(self.save)


def spotting_settings(args: LiveConfig, recognizer) -> dict:
    """threshold, release, min_windows and switch_hold (miburi.live.decisions) for this run: the
    flags where given, else the model's
    operating point where its card has one for this mode (gate or not), else the defaults."""
    card = dict(getattr(recognizer, "spotting", None) or {})
    if bool(card.get("no_gate")) != bool(args.no_gate):
        card = {}
    threshold = args.threshold if args.threshold is not None else float(card.get("threshold", DEFAULT_THRESHOLD))
    if args.release is not None:
        release = args.release
    elif args.threshold is None and "release" in card:
        release = float(card["release"])
    else:
        release = min(DEFAULT_RELEASE, 0.7 * threshold)
    if release > threshold:
        raise MiburiError(f"--release {release:g} must not be above --threshold {threshold:g}")
    return {"threshold": threshold, "release": release, "min_windows": int(card.get("min_windows", 2)),
            "switch_hold": int(card.get("switch_hold", 0))}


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
        from miburi.flow.methods import post_steps

        if recognizer.flow is None:
            return load_method(args.flow, weights=args.flow_weights)
        _log("note: --flow replaces the flow method the model was trained with")
        return load_method(args.flow, weights=args.flow_weights, **post_steps(recognizer.flow))  # pooled as trained
    return recognizer.flow if recognizer.flow is not None else load_method("dis-fast")


def run_live(args: LiveConfig, *, extra_sinks=(), stats=None, on_probs=None) -> int:
    """`extra_sinks`: more command sinks (objects with send/close) beside `sinks`, e.g. the
    demo's in-process robot; `stats`: a Stats to fill, for callers that report it; `on_probs`:
    called with (stream time, class probabilities) of every window, e.g. to replay spotting."""
    import torch

    from miburi.gesture.layout import NEGATIVE
    from miburi.gesture.tsn.rgb import RGB
    from miburi.live.decisions import DecisionConfig, Spotter
    from miburi.live.gate import GateConfig
    from miburi.live.pipeline import Pipeline, PipelineConfig
    from miburi.live.recognizer import load_recognizer
    from miburi.live.sources import open_source
    from miburi.live.stats import Stats
    from miburi.robot.commands import load_commands
    from miburi.robot.messages import command_message
    from miburi.robot.sinks import open_sink

    if args.threads:
        torch.set_num_threads(args.threads)
    stats = stats if stats is not None else Stats(on_event=_log)
    commands = load_commands(args.commands)
    recognizer = load_recognizer(_model_dir(args.model), **({"snippets": args.snippets} if args.snippets else {}))
    commands = commands.for_classes(recognizer.classes, strict=args.commands is not None)
    silent = [c for c in recognizer.classes if c != NEGATIVE and commands.get(c) is None]
    if silent:
        _log(f"note: {', '.join(silent)} {'has' if len(silent) == 1 else 'have'} no command in {commands.source}: "
             "recognised, nothing sent")
    flow = _flow(args, recognizer)
    if getattr(flow, "model_name", None) == RGB:  # the ring, the gate's energy and the windows are flow's
        raise MiburiError(f"{args.model}: an RGB-stream model scores clips (`miburi gesture eval`, fused with a flow "
                          "model's scores by `gesture fuse-scores`); live spotting reads flow")
    motion = GateConfig(energy_on=args.energy_on, energy_off=args.energy_off, hold=args.hold,
                        max_gesture=2 * args.window)
    # without the gate a gesture stays in the trailing window for `window` s: cool down that long
    cooldown = max(args.cooldown, args.window) if args.no_gate else args.cooldown
    cfg = DecisionConfig(**spotting_settings(args, recognizer), cooldown=cooldown,
                         max_latency=args.max_latency, gate=not args.no_gate, motion=motion)
    spotter = Spotter(recognizer.classes, cfg)
    sinks: list = []
    closers: list = []
    failed: set = set()  # the sinks already reported: their close (a flush of what failed) is not news
    try:
        for spec in args.sinks or ([] if extra_sinks else ["stdout"]):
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
                _send(sink, message, stats, failed)

        pipeline = Pipeline(stream, flow, recognizer, spotter, stats=stats, on_decision=on_decision,
                            on_frame=view[1] if view else None, on_probs=_both(view[0].on_probs if view else None, on_probs),
                            config=PipelineConfig(window=args.window, hop=args.hop, max_frames=args.max_frames,
                                                  duration=args.duration))
        ticker = _Ticker(stats) if args.stats else None
        try:
            with _sigterm_as_interrupt():
                pipeline.run()
        except KeyboardInterrupt:
            pipeline.stop()
            _log("interrupted")
        finally:
            if ticker is not None:
                ticker.stop()
    finally:
        for thing in sinks + closers:
            _close(thing, failed)
    if args.stats:
        print(f"miburi: stats: {stats.format()}", file=sys.stderr)
    return 0


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """systemd and roslaunch stop a node with SIGTERM: end the run as Ctrl-C does, so the sinks
    are closed and a --save recording is finalised instead of left as a hidden temp file."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    before = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, before)


def _why(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or str(exc) or type(exc).__name__


def _send(sink, message: dict, stats, failed: set) -> None:
    """One sink's failure (a full disk, a closed pipe, a dead robot) is reported once and
    counted (`sink_errors`); every other sink still gets every command."""
    try:
        sink.send(message)
    except Exception as exc:  # noqa: BLE001 - whatever a sink raises, the others go on
        stats.count("sink_errors")
        name = getattr(sink, "name", type(sink).__name__)
        if name not in failed:
            failed.add(name)
            _log(f"sink {name}: {_why(exc)}; the other sinks keep receiving commands")


def _close(thing, failed: set) -> None:
    """Close one sink or view; one that cannot must not keep the others open, and a sink whose
    send failed is not reported again for failing to flush the same bytes."""
    name = getattr(thing, "name", type(thing).__name__)
    try:
        thing.close()
    except Exception as exc:  # noqa: BLE001 - whatever it raises, the others are closed too
        if name not in failed:
            _log(f"{name}: {_why(exc)} on close")


def _both(a, b):
    if a is None or b is None:
        return a or b
    return lambda t, p: (a(t, p), b(t, p))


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
