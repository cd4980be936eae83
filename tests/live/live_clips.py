"""Tiny synthetic clips and a hand-built flow classifier for the live tests.

A textured background with a block (the "hand") that rests, moves, rests: real video (PyAV),
real flow (DIS), a real torch classifier whose weights are set by hand so that mean
horizontal flow means on-the-right / on-the-left, and no horizontal flow means none.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import torch
from torch import nn

W, H, FPS = 128, 96, 15
FLOW_SIZE = (64, 48)
CLASSES = ("on-the-left", "on-the-right", "none")


def background(seed: int = 0) -> np.ndarray:
    import cv2

    rng = np.random.default_rng(seed)
    noise = rng.integers(0, 255, (H // 4, W // 4, 3), dtype=np.uint8)
    return cv2.resize(noise, (W, H), interpolation=cv2.INTER_CUBIC)


def render(moves: list[tuple[int, tuple[int, int]]], *, seed: int = 0) -> np.ndarray:
    """`moves`: (frames, (dx, dy) px per frame) segments; the block starts near the left."""
    bg = background(seed)
    x, y = 8.0, 24.0
    frames = []
    for n, (dx, dy) in moves:
        for _ in range(n):
            img = bg.copy()
            xi, yi = int(round(x)), int(round(y))
            img[yi:yi + 48, xi:xi + 40] = (230, 60, 40)
            img[yi + 8:yi + 16, xi + 8:xi + 32] = (30, 30, 200)
            frames.append(img)
            x, y = x + dx, y + dy
    return np.stack(frames)


def write_video(path: Path, frames: np.ndarray, fps: int = FPS) -> Path:
    with av.open(str(path), mode="w") as out:
        stream = out.add_stream("mpeg4", rate=Fraction(fps))
        stream.width, stream.height, stream.pix_fmt = frames.shape[2], frames.shape[1], "yuv420p"
        stream.bit_rate = 4_000_000
        for f in frames:
            for pkt in stream.encode(av.VideoFrame.from_ndarray(f, format="rgb24")):
                out.mux(pkt)
        for pkt in stream.encode():
            out.mux(pkt)
    return path


RIGHT = [(15, (0, 0)), (21, (3, 0)), (24, (0, 0))]  # rest 1 s, move right 1.4 s, rest 1.6 s
STILL = [(60, (0, 0))]
DOWN = [(15, (0, 0)), (12, (0, 3)), (33, (0, 0))]  # motion, but not horizontal: "none"


class HorizontalMotion(nn.Module):
    """(N, 2L, H, W) px -> (N, 3) logits: mean x-flow * gain for right, minus for left, const none."""

    def __init__(self, length: int = 5, gain: float = 60.0, none: float = 2.0) -> None:
        super().__init__()
        self.pick = nn.Conv2d(2 * length, 1, 1, bias=False)
        self.head = nn.Linear(1, 3)
        with torch.no_grad():
            self.pick.weight.zero_()
            self.pick.weight[0, 0::2] = 1.0 / length  # mean of the x channels
            self.head.weight.copy_(torch.tensor([[-gain], [gain], [0.0]]))
            self.head.bias.copy_(torch.tensor([0.0, 0.0, none]))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.pick(x).mean(dim=(2, 3)))
