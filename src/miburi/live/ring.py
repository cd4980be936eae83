"""A pre-allocated ring of the most recent flow fields with their times and motion energy.

A field is whatever the recogniser keeps per frame pair: the (2,h,w) flow, or the crops its
network reads (`SnippetRecognizer.prepare`). Pre-allocated so a long run does no per-frame
allocation and memory stays flat; the recogniser copies its window out under the lock, so the flow thread can keep writing
while a window is being classified.
"""

from __future__ import annotations

import threading

import numpy as np


class FlowRing:
    def __init__(self, capacity: int, shape: tuple[int, ...]) -> None:
        if capacity < 2:
            raise ValueError("ring capacity must be >= 2")
        self.capacity = capacity
        self.flows = np.zeros((capacity, *shape), np.float32)
        self.t = np.zeros(capacity, np.float64)
        self.wall = np.zeros(capacity, np.float64)
        self.energy = np.zeros(capacity, np.float32)
        self.total = 0  # fields ever pushed; slot = total % capacity
        self._lock = threading.Lock()

    def push(self, t: float, wall: float, flow: np.ndarray, energy: float) -> None:
        """A field (float32, the ring's shape), timestamped with the pair's second frame."""
        with self._lock:
            i = self.total % self.capacity
            self.flows[i] = flow
            self.t[i], self.wall[i], self.energy[i] = t, wall, energy
            self.total += 1

    def _order(self) -> np.ndarray:
        n = min(self.total, self.capacity)
        return (np.arange(self.total - n, self.total) % self.capacity).astype(np.int64)

    @property
    def latest_t(self) -> float | None:
        with self._lock:
            return float(self.t[(self.total - 1) % self.capacity]) if self.total else None

    def since(self, t_after: float | None, t_upto: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, wall, energy) of the fields with t_after < t <= t_upto, oldest first."""
        with self._lock:
            idx = self._order()
            t = self.t[idx]
            keep = np.ones(len(idx), bool)
            if t_after is not None:
                keep &= t > t_after
            if t_upto is not None:
                keep &= t <= t_upto
            idx = idx[keep]
            return self.t[idx].copy(), self.wall[idx].copy(), self.energy[idx].copy()

    def window(self, t_end: float, seconds: float) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the fields (T, ...) and times (T,) with t_end - seconds < t <= t_end."""
        with self._lock:
            idx = self._order()
            t = self.t[idx]
            idx = idx[(t > t_end - seconds) & (t <= t_end)]
            return self.flows[idx].copy(), self.t[idx].copy()
