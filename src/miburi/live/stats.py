"""Always-on measurements of the live pipeline: per-stage timings and event counters.

Measured all the time (not only with --stats) because they are what tells an operator *why*
commands come late — decode, flow or the recogniser — and they cost a few dict updates per
frame. Thread-safe: capture, flow and recognition run in different threads.
"""

from __future__ import annotations

import collections
import threading
import time
from contextlib import contextmanager
from typing import Iterator

import numpy as np

STAGES = ("decode", "flow", "recognise", "decision")


class Stats:
    def __init__(self, *, keep: int = 200, on_event=None) -> None:
        self.on_event = on_event  # called with each event's message (e.g. print to stderr)
        self._lock = threading.Lock()
        self._times: dict[str, collections.deque[float]] = {}
        self._totals: dict[str, tuple[int, float]] = {}
        self.counts: collections.Counter[str] = collections.Counter()
        self.keep = keep
        self.started = time.monotonic()
        self.events: collections.deque[str] = collections.deque(maxlen=50)
        # (perf_counter, process CPU time) at the first and the latest frame: a rate and a CPU
        # share over streaming alone, without model loading or start-up
        self.first_frame: tuple[float, float] | None = None
        self.last_frame: tuple[float, float] | None = None

    def add_time(self, stage: str, seconds: float) -> None:
        with self._lock:
            self._times.setdefault(stage, collections.deque(maxlen=self.keep)).append(seconds)
            n, total = self._totals.get(stage, (0, 0.0))
            self._totals[stage] = (n + 1, total + seconds)

    @contextmanager
    def time(self, stage: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.add_time(stage, time.perf_counter() - t0)

    def count(self, name: str, n: int = 1) -> None:
        with self._lock:
            self.counts[name] += n
            if name == "frames":
                self.last_frame = (time.perf_counter(), time.process_time())
                self.first_frame = self.first_frame or self.last_frame

    def streaming(self) -> tuple[int, float, float] | None:
        """(frames, wall s, CPU s) from the first frame to the latest; None before two frames."""
        with self._lock:
            first, last, frames = self.first_frame, self.last_frame, self.counts.get("frames", 0)
        if first is None or frames < 2 or last[0] <= first[0]:
            return None
        return frames, last[0] - first[0], last[1] - first[1]

    def set_count(self, name: str, value: int) -> None:
        """For counters owned elsewhere (e.g. a queue's drop count): mirror the latest value."""
        with self._lock:
            self.counts[name] = value

    def event(self, message: str) -> None:
        """A rare noteworthy event (source reopened, ROS master down): kept for the report."""
        with self._lock:
            self.events.append(f"{time.monotonic() - self.started:7.2f}s {message}")
        if self.on_event is not None:
            self.on_event(message)

    def snapshot(self) -> dict:
        """Timings in ms (median, p95 of the recent `keep`, mean over all) and the counters."""
        with self._lock:
            stages = {}
            for stage, recent in self._times.items():
                arr = np.asarray(recent, dtype=np.float64) * 1000.0
                n, total = self._totals[stage]
                stages[stage] = {"n": n, "median_ms": float(np.median(arr)),
                                 "p95_ms": float(np.percentile(arr, 95)), "mean_ms": total * 1000.0 / n}
            return {"elapsed_s": time.monotonic() - self.started, "stages": stages, "counts": dict(self.counts)}

    def format(self) -> str:
        snap = self.snapshot()
        order = [s for s in STAGES if s in snap["stages"]] + sorted(set(snap["stages"]) - set(STAGES))
        parts = [f"{s} {snap['stages'][s]['median_ms']:.1f}/{snap['stages'][s]['p95_ms']:.1f}ms" for s in order]
        counts = " ".join(f"{k}={v}" for k, v in sorted(snap["counts"].items()))
        return f"[{snap['elapsed_s']:.1f}s] " + " | ".join(parts + ([counts] if counts else []))
