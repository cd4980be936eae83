"""Gesture spotting: from motion energy and window probabilities to one command per gesture.

A continuous classifier answers every 0.25 s, but a robot must act once per gesture. So:
1. the motion gate (gate.py) finds where a gesture starts and ends; no motion, no command,
   whatever the classifier says (and no classification at all while nothing moves);
2. while the gate is open, a class counts only once its probability stays >= `threshold` for
   `min_windows` windows, and keeps counting until it falls below `release` (hysteresis);
3. when the gate closes the class with the most support is the gesture — unless it is `none`
   or nothing passed the threshold (rejected). A gesture starting within `cooldown` s of the end
   of the last commanded one is suppressed (one gesture split by a pause is one command), and
   one that would reach the robot later than `max_latency` s after the person stopped is
   dropped: a late "yes" is worse than none.
4. with the gate, a gesture still moving when the source ends (or the run is stopped: the
   gate's last motion within `end_still` s of the end) is `cut`, never commanded: a recording
   that stops mid-motion (a sign cut off, a clip trimmed at its last frame) has not shown that
   the gesture ended. One that had come to rest is decided as usual, and so is a classifier
   segment (without the gate nothing says whether the person still moves).
With `gate=False` segments come from the classifier alone: a segment opens when a class other
than `none` passes the threshold and closes when no class is held any more. Gestures done back
to back never let it fall to `none`, so a new class taking over ends one gesture and starts the
next, with two guards against reading one gesture as two (`switch_hold` windows): a class held
briefly and more weakly than the one taking over was that gesture's start misread; a class
that takes over and then falls to nothing within `switch_hold` windows was the previous
gesture's end misread (unless the stream ended: then nothing showed it was over).
"""

from __future__ import annotations

import collections
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .gate import GateConfig, MotionGate

KINDS = ("command", "rejected", "cooldown", "stale", "short", "cut")


@dataclass(frozen=True)
class DecisionConfig:
    threshold: float = 0.5
    release: float = 0.35
    min_windows: int = 2
    switch_hold: int = 0  # without a gate: windows a class must have been held before another one ends it
    cooldown: float = 1.0  # s after the end of a commanded gesture
    min_gesture: float = 0.5
    max_latency: float = 2.0
    pre_roll: float = 0.5  # s of rest before a gesture that its windows include
    end_still: float = 0.25  # s of rest before the end of the source that a gesture needs not to be `cut`
    none_class: str = "none"
    gate: bool = True
    motion: GateConfig = field(default_factory=GateConfig)


@dataclass(frozen=True)
class Decision:
    kind: str  # one of KINDS; only "command" goes to the robot
    gesture: str | None
    confidence: float
    start: float  # the gesture's span on the stream's timeline (s)
    end: float
    t: float  # stream time of the decision
    latency: float  # wall seconds from the gesture's end to the decision
    reason: str = ""


@dataclass
class _Segment:
    start: float
    support: dict[str, float] = field(default_factory=lambda: collections.defaultdict(float))
    hits: dict[str, int] = field(default_factory=lambda: collections.defaultdict(int))
    active: str | None = None
    run: tuple[str | None, int] = (None, 0)
    after: str | None = None  # the gesture this one took over from, back to back (no gate)


class Spotter:
    def __init__(self, classes: Sequence[str], config: DecisionConfig | None = None) -> None:
        self.classes = tuple(classes)
        self.cfg = config or DecisionConfig()
        self.gate = MotionGate(self.cfg.motion)
        self.segment: _Segment | None = None
        self._closed: tuple[_Segment, float, float] | None = None  # (segment, end, end_wall)
        self._last_wall = 0.0
        self.last_command_end: float | None = None
        self.last_command: str | None = None
        self._cut = False  # the segment being decided was cut off by the end of the stream
        self._ending = False  # deciding at the end of the stream

    # -- motion ----------------------------------------------------------------------------
    def motion(self, t: float, wall: float, energy: float) -> None:
        """Feed one flow field's energy (in time order, before `step` for that time)."""
        self._last_wall = wall
        if not self.cfg.gate or self._closed is not None:
            return
        event = self.gate.update(t, wall, energy)
        if event is None:
            return
        if event.kind == "open":
            self.segment = _Segment(start=event.start)
        elif self.segment is not None:
            self._closed, self.segment = (self.segment, event.end, event.end_wall), None

    @property
    def wants_probs(self) -> bool:
        """Whether the next `step` needs window probabilities (idle gate: no need to recognise)."""
        return not self.cfg.gate or self.segment is not None or self._closed is not None

    def window_start(self) -> float | None:
        """Where windows should begin while a gesture is spotted: just before it started, so they
        cover all of it and none of an earlier gesture (a clip, as in training)."""
        seg = self.segment or (self._closed[0] if self._closed else None)
        return None if seg is None or not self.cfg.gate else seg.start - self.cfg.pre_roll

    # -- probabilities ---------------------------------------------------------------------
    def step(self, t: float, probs: np.ndarray | None, now: float) -> list[Decision]:
        """One window's probabilities at stream time `t` (`now`: time.monotonic())."""
        if not self.cfg.gate and probs is not None:
            self._classifier_segments(t, np.asarray(probs, np.float64))
        seg = self.segment or (self._closed[0] if self._closed else None)
        if seg is not None and probs is not None:
            switched = self._vote(seg, np.asarray(probs, np.float64))
            if switched and not self.cfg.gate and seg is self.segment and self._closed is None \
                    and not self._misread(seg, switched):
                # without a gate, gestures done back to back never let the classifier fall to
                # `none` in between: a new class taking over ends one gesture and starts the next
                new = _Segment(start=t, after=max(seg.support, key=seg.support.get, default=None))
                new.active, new.run = switched, seg.run
                new.support[switched] = seg.support.pop(switched)
                new.hits[switched] = seg.hits.pop(switched)
                self._closed, self.segment = (seg, t, self._last_wall), new
                seg = new
            idle = (None, self.cfg.none_class)
            if not self.cfg.gate and seg is self.segment and seg.active in idle and seg.run[0] in idle:
                self._closed, self.segment = (seg, t, self._last_wall), None  # nothing held any more
        if self._closed is None:
            return []
        closed, end, end_wall = self._closed
        self._closed = None
        return [self._decide(closed, end, end_wall, t, now)]

    def _misread(self, seg: _Segment, switched: str) -> bool:
        """A class held for fewer than `switch_hold` windows before `switched` took over was the
        start of this gesture misread (the first second of stop-follow-me looks like yes), not a
        gesture of its own: its support is dropped and the segment goes on as `switched`. Not so
        if it was held more surely than `switched` is now: a start misread is the weaker reading
        (a stream that begins mid-gesture shows a whole gesture in only a few windows)."""
        others = [c for c in seg.hits if c not in (switched, self.cfg.none_class)]
        if max((seg.hits[c] for c in others), default=0) >= self.cfg.switch_hold:
            return False
        now = seg.support[switched] / max(seg.hits[switched], 1)
        if any(seg.support[c] / seg.hits[c] > now for c in others if seg.hits[c] >= self.cfg.min_windows):
            return False
        for c in others:
            seg.support.pop(c, None)
            seg.hits.pop(c, None)
        return True

    def _classifier_segments(self, t: float, p: np.ndarray) -> None:
        top = int(np.argmax(p))
        if self.segment is None and self.classes[top] != self.cfg.none_class and p[top] >= self.cfg.threshold:
            self.segment = _Segment(start=t)

    def finish(self, t: float, wall: float, probs: np.ndarray | None, now: float) -> list[Decision]:
        """End of stream: a gesture still open ends with its last motion; if the person was
        still moving it is decided `cut` (what it looked like is reported, nothing commanded)."""
        self._ending = True
        if self.segment is not None and self._closed is None:
            self._cut = self.cfg.gate and self.gate.open and t - self.gate.last_motion < self.cfg.end_still
            event = self.gate.force_close(t, wall) if self.cfg.gate else None
            end, end_wall = (event.end, event.end_wall) if event else (t, wall)
            self._closed, self.segment = (self.segment, end, end_wall), None
        try:
            return self.step(t, probs, now)
        finally:
            self._cut = self._ending = False

    def _vote(self, seg: _Segment, p: np.ndarray) -> str | None:
        """Update the segment's held class; returns a newly held class when it replaces another
        gesture that already had support in this segment."""
        cfg = self.cfg
        switched = None
        if seg.active is not None and p[self.classes.index(seg.active)] < cfg.release:
            seg.active = None
            seg.run = (None, 0)
        if seg.active is None:
            top = int(np.argmax(p))
            name = self.classes[top]
            if p[top] >= cfg.threshold:
                n = seg.run[1] + 1 if seg.run[0] == name else 1
                seg.run = (name, n)
                if n >= cfg.min_windows:
                    others = [c for c in seg.support if c not in (name, cfg.none_class)]
                    if others and name != cfg.none_class:
                        switched = name
                    seg.active = name
            else:
                seg.run = (None, 0)
        if seg.active is not None:
            seg.support[seg.active] += float(p[self.classes.index(seg.active)])
            seg.hits[seg.active] += 1
        return switched

    def _decide(self, seg: _Segment, end: float, end_wall: float, t: float, now: float) -> Decision:
        cfg = self.cfg
        latency = max(0.0, now - end_wall)

        def out(kind: str, gesture: str | None, conf: float, reason: str = "") -> Decision:
            return Decision(kind, gesture, conf, seg.start, end, t, latency, reason)

        if cfg.gate and end - seg.start < cfg.min_gesture:
            return out("short", None, 0.0, f"{end - seg.start:.2f}s of motion < {cfg.min_gesture:g}s")
        if not seg.support:
            return out("rejected", None, 0.0, f"no class held p >= {cfg.threshold:g}")
        best = max(seg.support, key=lambda c: (seg.support[c], seg.hits[c]))
        conf = seg.support[best] / seg.hits[best]
        if best == cfg.none_class:
            return out("rejected", best, conf, "not a gesture")
        if self._cut:
            return out("cut", best, conf, "the source ended before the gesture did")
        if seg.after is not None and not self._ending and seg.hits[best] < cfg.switch_hold:
            return out("rejected", best, conf, f"held {seg.hits[best]} windows after {seg.after}: its end misread")
        # without a gate the cooldown guards against the same gesture firing again while it is
        # still in the trailing window; a different gesture may follow at once
        same = cfg.gate or best == self.last_command
        if same and self.last_command_end is not None and seg.start < self.last_command_end + cfg.cooldown:
            return out("cooldown", best, conf, f"within {cfg.cooldown:g}s of the last commanded gesture")
        if latency > cfg.max_latency:
            return out("stale", best, conf, f"{latency:.2f}s late > max latency {cfg.max_latency:g}s")
        self.last_command_end, self.last_command = end, best
        return out("command", best, conf)
