"""Frames in, decisions out: flow once per frame pair, a ring of recent flow, a sliding window.

Threads: the source reads in its own thread (sources.FrameStream); flow runs in a worker that
pulls frames (the drop-oldest queue between them means capture never waits for flow); the
caller's thread recognises the newest window every `hop` s and runs the spotter. With `sync`
(the default for files read as fast as possible) flow and recognition alternate in one thread,
so an offline run sees every window at exactly the same stream times on any machine.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch

from miburi.errors import MiburiError
from miburi.flow.frames import pair_flow
from miburi.gesture.data.video import resize_frame

from .decisions import Decision, Spotter
from .recognizer import WindowRecognizer, prepared
from .ring import FlowRing
from .session import Frame
from .sources import FrameStream
from .stats import Stats

REF_WIDTH = 160  # motion energy is expressed as if the flow were this wide, in px/s
MAX_GAP = 0.5  # s; frames further apart than this are not paired (reopen, long drop)


def motion_energy(flow: np.ndarray, dt: float, *, q: float = 99.5) -> float:
    """A high percentile of |flow - median flow| in px/s at REF_WIDTH. The median is the camera's
    own translation (a robot head pans and shakes); a gesturing arm covers a percent or two of
    the image, so a mean would drown it in the background and a max would chase noise."""
    u, v = flow[0].ravel(), flow[1].ravel()
    mag = np.hypot(u - np.median(u), v - np.median(v))
    k = min(mag.size - 1, int(mag.size * q / 100.0))
    return float(np.partition(mag, k)[k]) * (REF_WIDTH / flow.shape[-1]) / max(dt, 1e-3)


@dataclass(frozen=True)
class PipelineConfig:
    window: float = 4.0  # s of flow each recognition sees
    hop: float = 0.25  # s between recognitions
    always_recognise: bool = False  # also classify while nothing moves (for a live view)
    max_frames: int | None = None
    duration: float | None = None  # wall seconds, then stop


class Pipeline:
    def __init__(self, stream: FrameStream, flow: torch.nn.Module, recognizer: WindowRecognizer,
                 spotter: Spotter, *, config: PipelineConfig | None = None, stats: Stats | None = None,
                 sync: bool | None = None, on_decision: Callable[[Decision], None] | None = None,
                 on_probs: Callable[[float, np.ndarray], None] | None = None,
                 on_frame: Callable[[Frame, np.ndarray | None], None] | None = None) -> None:
        self.stream, self.flow, self.recognizer, self.spotter = stream, flow, recognizer, spotter
        self.cfg = config or PipelineConfig()
        self.stats = stats or stream.stats
        self.sync = (not stream.live and not stream.pace) if sync is None else sync
        self.on_decision, self.on_probs, self.on_frame = on_decision, on_probs, on_frame
        self.flow_size = tuple(recognizer.flow_size)
        self._prepare, self._predict = prepared(recognizer)
        self.ring: FlowRing | None = None
        self.decisions: list[Decision] = []
        self._stop = threading.Event()
        self._new = threading.Condition()
        self._next_tick: float | None = None
        self._fed_t: float | None = None  # last field time given to the spotter
        self._first_t: float | None = None  # time of the first field
        self._error: BaseException | None = None
        self._done = False
        self._last: tuple[float, float] = (0.0, 0.0)  # (t, wall) of the newest field

    # -- flow ------------------------------------------------------------------------------
    def _flow_loop(self) -> None:
        prev: tuple[Frame, np.ndarray] | None = None
        t_start = time.monotonic()
        try:
            for n, frame in enumerate(self.stream):
                if self._stop.is_set():
                    break
                self.stats.count("frames")
                with self.stats.time("flow"):
                    img = resize_frame(frame.image, self.flow_size)
                    flow, dt = None, frame.t - prev[0].t if prev is not None else 0.0
                    if prev is not None and 0 < dt <= MAX_GAP:
                        with torch.inference_mode():
                            flow = pair_flow(self.flow, np.stack([prev[1], img]), [0], workers=1)[0].numpy()
                    elif prev is not None:
                        self.stats.count("unpaired_frames")
                    prev = (frame, img)
                if flow is not None:
                    flow = self._per_frame(flow, dt)
                    self._push(frame, flow, dt)
                if self.on_frame is not None:
                    self.on_frame(frame, flow)
                if self.sync:
                    self._tick_due()
                if self.cfg.max_frames is not None and n + 1 >= self.cfg.max_frames:
                    break
                if self.cfg.duration is not None and time.monotonic() - t_start >= self.cfg.duration:
                    break
        except BaseException as exc:  # noqa: BLE001 - re-raised in the caller's thread
            self._error = exc
        finally:
            self.stream.close()
            with self._new:
                self._done = True
                self._new.notify_all()

    def _per_frame(self, flow: np.ndarray, dt: float) -> np.ndarray:
        """A field across dropped frames spans several frame intervals; the recogniser was
        trained on one-interval fields, so scale it to the source's frame interval."""
        fps = self.stream.fps
        if not fps or dt <= 0:
            return flow
        scale = 1.0 / (fps * dt)
        if abs(scale - 1.0) < 0.2:
            return flow
        self.stats.count("rescaled_fields")
        return flow * np.float32(scale)

    def _push(self, frame: Frame, flow: np.ndarray, dt: float) -> None:
        # the recogniser's per-field work (camera motion, crops) done once per field here, not
        # once per window each field is in (~30 windows at the default hop)
        field = self._prepare(flow[None])[0]
        if self.ring is None:
            fps = max(self.stream.fps or 30.0, 30.0)
            self.ring = FlowRing(int(fps * 2 * self.cfg.window) + 8, field.shape)
        wall = frame.t if self.sync else frame.wall  # a file read at its own pace: its clock is media time
        self.ring.push(frame.t, wall, field, motion_energy(flow, dt))
        with self._new:
            self._last = (frame.t, wall)
            self._new.notify_all()

    # -- recognition -----------------------------------------------------------------------
    def _tick_due(self) -> None:
        """Run the ticks whose time has come (the newest one only, if recognition lags)."""
        if self.ring is None or self.ring.latest_t is None:
            return
        latest = self.ring.latest_t
        if self._next_tick is None:
            self._next_tick = latest
        if latest < self._next_tick:
            return
        skipped = int((latest - self._next_tick) // self.cfg.hop)
        if skipped:
            self.stats.count("skipped_windows", skipped)
        self._next_tick += (skipped + 1) * self.cfg.hop
        self._tick(latest)

    def _tick(self, t: float, *, final: bool = False) -> None:
        times, walls, energy = self.ring.since(self._fed_t, t)
        for ti, wi, ei in zip(times, walls, energy):
            self.spotter.motion(float(ti), float(wi), float(ei))
        if len(times):
            self._fed_t = float(times[-1])
        probs = None
        if self._first_t is None and len(times):
            self._first_t = float(times[0])
        start = self.spotter.window_start()
        # a trailing window still filling (stream start) holds part of a gesture at most: too
        # little to classify, and what such windows say is mostly wrong
        filling = start is None and self._first_t is not None and t - self._first_t < 0.8 * self.cfg.window
        if (self.spotter.wants_probs or self.cfg.always_recognise) and not filling:
            flows, _ = self.ring.window(t, self.cfg.window if start is None else t - start)
            if len(flows):
                with self.stats.time("recognise"):
                    probs = self._predict(flows)
                self.stats.count("windows")
                if getattr(self.recognizer, "last_unfamiliar", False):
                    self.stats.count("unfamiliar_windows")  # unlike every training clip: no gesture named
                if self.on_probs is not None:
                    self.on_probs(t, probs)
        with self.stats.time("decision"):
            # a file read as fast as it goes has no "late": its decisions are judged in media time,
            # so its commands are the same on any machine and under any load
            now = t if self.sync else time.monotonic()
            if final:
                decisions = self.spotter.finish(t, self._last[1], probs, now)
            else:
                decisions = self.spotter.step(t, probs, now)
            for d in decisions:
                self.stats.count(f"decision_{d.kind}")
                self.decisions.append(d)
                if self.on_decision is not None:
                    self.on_decision(d)

    def run(self) -> list[Decision]:
        """Until the source ends (or `max_frames`/`duration`/`stop()`); returns every decision."""
        if self.sync:
            self._flow_loop()
        else:
            worker = threading.Thread(target=self._flow_loop, daemon=True, name="flow")
            worker.start()
            t_end = None if self.cfg.duration is None else time.monotonic() + self.cfg.duration
            try:
                while True:
                    with self._new:
                        if not self._done:
                            self._new.wait(0.1)
                        done = self._done
                    if done:
                        break
                    if t_end is not None and time.monotonic() >= t_end:  # even if no frame ever comes
                        self.stop()
                    self._tick_due()
            finally:
                self.stop()
                worker.join(5.0)
        if self._error is not None:
            if isinstance(self._error, (MiburiError, KeyboardInterrupt)):
                raise self._error
            raise MiburiError(f"live pipeline failed: {type(self._error).__name__}: {self._error}") from self._error
        if self.ring is not None and self.ring.latest_t is not None:
            self._tick(self.ring.latest_t, final=True)
        return self.decisions

    def stop(self) -> None:
        self._stop.set()
        self.stream.close()
