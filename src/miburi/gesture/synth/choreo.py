"""Keyframe timelines for pose keys: moves with minimum-jerk easing plus additive oscillations.

Gestures are written as a sequence of moves (`to`), holds and oscillations in seconds; user speed
and amplitude and per-repetition timing jitter are applied here, once, for every gesture.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _amp_applies(key: str) -> bool:
    """Weights, knee foreshortening and walking positions are not scaled by a user's amplitude."""
    return key not in ("tl", "px", "fl.x", "fr.x") and not key.endswith((".hw", ".e"))


def _key(name: str) -> str:
    return name.replace("_", ".", 1) if name[:2] in ("d_", "n_", "fl", "fr") else name


def min_jerk(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10 - 15 * u + 6 * u * u)


@dataclass
class _Osc:
    key: str
    t0: float
    t1: float
    amp: float
    cycles: float
    shape: str
    phase: float


@dataclass
class Seq:
    """A pose timeline starting at rest; times in seconds from the clip start."""

    rest: dict[str, float]
    t: float
    speed: float = 1.0
    amp: float = 1.0
    rng: np.random.Generator | None = None
    jitter: float = 0.0
    points: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    oscs: list[_Osc] = field(default_factory=list)
    events: dict[str, float] = field(default_factory=dict)

    def __post_init__(self):
        self.cur = dict(self.rest)
        self.points = {k: [(0.0, v)] for k, v in self.rest.items()}

    def _dur(self, dt: float) -> float:
        j = self.rng.uniform(1 - self.jitter, 1 + self.jitter) if self.rng is not None and self.jitter else 1.0
        return max(1e-3, dt * j / self.speed)

    def _scaled(self, k: str, v: float) -> float:
        if k not in self.rest:
            raise KeyError(f"unknown pose key {k!r}")
        if not _amp_applies(k):
            return v
        return self.rest[k] + self.amp * (v - self.rest[k])

    def to(self, dt: float, pose: dict[str, float] | None = None, **kw: float) -> "Seq":
        """Move the given keys to new values over dt seconds (other keys hold)."""
        dt = self._dur(dt)
        for k, v in {**(pose or {}), **{_key(a): b for a, b in kw.items()}}.items():
            v = self._scaled(k, float(v))
            self.points[k] += [(self.t, self.cur[k]), (self.t + dt, v)]
            self.cur[k] = v
        self.t += dt
        return self

    def hold(self, dt: float) -> "Seq":
        self.t += self._dur(dt)
        return self

    def back(self, dt: float) -> "Seq":
        """Return every key that moved to rest."""
        moved = {k: self.rest[k] for k, v in self.cur.items() if v != self.rest[k]}
        dt = self._dur(dt)
        for k, v in moved.items():
            self.points[k] += [(self.t, self.cur[k]), (self.t + dt, v)]
            self.cur[k] = v
        self.t += dt
        return self

    def osc(self, dt: float, waves: list[tuple], *, speed_scaled: bool = True) -> "Seq":
        """Oscillate keys while holding, for dt seconds. Each wave is (key, amp, cycles[, shape[,
        phase]]); shape 'sin' swings both ways with soft onset, 'pulse' goes out and back."""
        dt = self._dur(dt) if speed_scaled else dt
        for w in waves:
            key, amp, cycles = _key(w[0]), float(w[1]), float(w[2])
            shape = w[3] if len(w) > 3 else "sin"
            phase = float(w[4]) if len(w) > 4 else 0.0
            if key not in self.rest:
                raise KeyError(f"unknown pose key {key!r}")
            a = amp * self.amp if _amp_applies(key) else amp
            self.oscs.append(_Osc(key, self.t, self.t + dt, a, cycles, shape, phase))
        self.t += dt
        return self

    def mark(self, name: str) -> "Seq":
        self.events[name] = self.t
        return self

    def evaluate(self, times: np.ndarray) -> dict[str, np.ndarray]:
        """Every key's value at the given times."""
        out: dict[str, np.ndarray] = {}
        for k, pts in self.points.items():
            tk = np.array([p[0] for p in pts])
            vk = np.array([p[1] for p in pts])
            v = np.full(len(times), vk[-1])
            for i in range(len(pts) - 1):
                t0, t1 = tk[i], tk[i + 1]
                if t1 <= t0:
                    continue
                sel = (times >= t0) & (times < t1)
                v[sel] = vk[i] + (vk[i + 1] - vk[i]) * min_jerk((times[sel] - t0) / (t1 - t0))
            out[k] = v
        for o in self.oscs:
            u = (times - o.t0) / max(o.t1 - o.t0, 1e-6)
            on = (u >= 0) & (u <= 1)
            ph = 2 * np.pi * o.cycles * u[on] + o.phase
            if o.shape == "pulse":
                w = 0.5 * (1 - np.cos(ph))
            else:
                env = min_jerk(np.minimum(u[on], 1 - u[on]) / 0.2)
                w = np.sin(ph) * env
            out[o.key][on] += o.amp * w
        return out
