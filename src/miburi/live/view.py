"""The annotated live view: frame, flow colour map, class probabilities, commands, timings.

Callbacks from the pipeline threads only store references (`ViewState`); drawing happens in
whoever asks for a picture (the web view's thread, or the recorder), so watching the robot
never slows its recognition.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Sequence

import cv2
import numpy as np

from miburi.flow.viz import flow_to_color

TILE = (320, 240)  # (W, H) of the frame and flow tiles
GREEN, GREY, WHITE, AMBER = (60, 200, 90), (90, 90, 90), (235, 235, 235), (240, 180, 40)


@dataclass
class ViewState:
    classes: Sequence[str]
    frame: np.ndarray | None = None
    flow: np.ndarray | None = None  # (2,h,w) px
    t: float = 0.0
    probs: np.ndarray | None = None
    said: list[str] = field(default_factory=list)  # recent commands / decisions, newest last
    stats: object | None = None  # a live.stats.Stats, shown at the bottom
    updated: float = 0.0
    lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def on_frame(self, frame, flow) -> None:
        with self.lock:
            self.frame, self.t, self.updated = frame.image, frame.t, time.monotonic()
            if flow is not None:
                self.flow = flow

    def on_probs(self, t: float, probs: np.ndarray) -> None:
        with self.lock:
            self.probs = probs

    def on_decision(self, d) -> None:
        text = f"{d.t:6.2f}s {d.kind}: {d.gesture or '-'} {d.confidence:.2f}"
        with self.lock:
            self.said = (self.said + [text])[-4:]

    def snapshot(self) -> dict:
        with self.lock:
            return {"frame": self.frame, "flow": self.flow, "t": self.t, "probs": self.probs,
                    "said": list(self.said), "classes": list(self.classes),
                    "stats": self.stats.format() if self.stats is not None else ""}


def _text(img: np.ndarray, text: str, org: tuple[int, int], colour=WHITE, scale: float = 0.45) -> None:
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv2.LINE_AA)


def render(snap: dict) -> np.ndarray:
    """One picture (even width and height, for video encoders) of the state."""
    w, h = TILE
    classes = snap["classes"]
    rows = len(classes)
    panel_h = 16 * rows + 16 * 6
    out = np.full((h + panel_h, 2 * w, 3), 24, np.uint8)
    if snap["frame"] is not None:
        out[:h, :w] = cv2.resize(snap["frame"], TILE, interpolation=cv2.INTER_AREA)
    if snap["flow"] is not None:
        flow = np.ascontiguousarray(snap["flow"].transpose(1, 2, 0))
        scale = max(2.0, float(np.percentile(np.hypot(flow[..., 0], flow[..., 1]), 99)))  # no noise blown up
        colour = flow_to_color(flow, max_flow=scale)
        out[:h, w:] = cv2.resize(colour, TILE, interpolation=cv2.INTER_NEAREST)
    _text(out, f"t={snap['t']:.2f}s", (6, 16))
    _text(out, "flow", (w + 6, 16))
    y0, probs = h + 8, snap["probs"]
    top = int(np.argmax(probs)) if probs is not None else -1
    for i, name in enumerate(classes):
        y = y0 + 16 * i
        p = float(probs[i]) if probs is not None else 0.0
        cv2.rectangle(out, (130, y + 2), (130 + int(p * 300), y + 12), GREEN if i == top else GREY, -1)
        _text(out, f"{name:>14s}", (4, y + 12), scale=0.4)
        _text(out, f"{p:.2f}", (436, y + 12), scale=0.4)
    y = y0 + 16 * rows + 14
    for line in snap["said"]:
        _text(out, line, (6, y), AMBER if " command:" in line else WHITE)
        y += 16
    _text(out, snap["stats"][:100], (6, out.shape[0] - 6), scale=0.35)
    return out
