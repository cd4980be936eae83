"""The motion-energy gate: where a gesture starts and ends, from one number per flow field.

Thresholds are relative to a noise floor (a low quantile of the energy seen while nothing
happened, over the last `floor_window` s) as well as absolute: a shaking robot head, sensor
noise or a flickering light raise the floor, and a gesture then has to stand out from *that*,
not from zero. The energy is median-smoothed over 3 fields so a single-frame glitch (a decode
error, a flash) cannot open the gate.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GateConfig:
    energy_on: float = 6.0  # px/s at the reference width: absolute minimum to open
    energy_off: float = 4.0  # below this (and below off_ratio x floor) the motion has stopped
    on_ratio: float = 1.5
    off_ratio: float = 1.25
    hold: float = 0.4  # s of stillness that ends a gesture
    max_gesture: float = 8.0  # s; longer motion is cut (and decided) here
    floor_window: float = 10.0
    floor_quantile: float = 0.2
    warmup: int = 5  # fields seen before the gate may open (no floor yet)


@dataclass(frozen=True)
class GateEvent:
    kind: str  # "open" or "close"
    start: float
    end: float = 0.0
    end_wall: float = 0.0


class MotionGate:
    def __init__(self, config: GateConfig | None = None) -> None:
        self.cfg = config or GateConfig()
        self._recent: collections.deque[float] = collections.deque(maxlen=3)
        self._quiet: collections.deque[tuple[float, float]] = collections.deque()
        self.start: float | None = None  # open since
        self._last: tuple[float, float] = (0.0, 0.0)  # (t, wall) of the last field with motion

    @property
    def open(self) -> bool:
        return self.start is not None

    @property
    def last_motion(self) -> float:
        """Stream time of the last field whose (median) energy was above the close level."""
        return self._last[0]

    def floor(self) -> float:
        if not self._quiet:
            return 0.0
        return float(np.quantile([e for _, e in self._quiet], self.cfg.floor_quantile))

    def levels(self) -> tuple[float, float]:
        """The (open, close) thresholds right now."""
        f, c = self.floor(), self.cfg
        return max(c.energy_on, c.on_ratio * f), max(c.energy_off, c.off_ratio * f)

    def update(self, t: float, wall: float, energy: float) -> GateEvent | None:
        self._recent.append(float(energy))
        e = float(np.median(self._recent))
        on, off = self.levels()
        c = self.cfg
        if self.start is None:
            self._quiet.append((t, float(energy)))
            while self._quiet and self._quiet[0][0] < t - c.floor_window:
                self._quiet.popleft()
            if e >= on and len(self._quiet) > c.warmup:
                self.start, self._last = t, (t, wall)
                return GateEvent("open", t)
            return None
        if e >= off:
            self._last = (t, wall)
        if t - self._last[0] >= c.hold:
            return self._close(*self._last)
        if t - self.start >= c.max_gesture:
            return self._close(t, wall)
        return None

    def _close(self, end: float, end_wall: float) -> GateEvent:
        start, self.start = self.start, None
        return GateEvent("close", start, end, end_wall)

    def force_close(self, t: float, wall: float) -> GateEvent | None:
        """End of stream while open: the gesture ends with the last motion seen."""
        return self._close(*self._last) if self.start is not None else None
