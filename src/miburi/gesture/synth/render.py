"""Layered rendering: warp each part's sprite with its affine, composite back to front, and write
the part's label wherever it ends up on top. The same affines are the ground truth, so the flow
reconstructed from them is exact for the rendered pixels (up to anti-aliased part edges).

Speed: every sprite is warped only into the bounding box it covers, so the cost is about one
full-frame warp (the background, skipped when the camera is still) plus the parts' areas.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from miburi.gesture.synth.sprite import Sprite


def to3(m: np.ndarray) -> np.ndarray:
    """(..., 2, 3) -> (..., 3, 3) homogeneous."""
    out = np.zeros(m.shape[:-2] + (3, 3))
    out[..., :2, :] = m
    out[..., 2, 2] = 1.0
    return out


@dataclass
class Layer:
    """A part: its label, its sprite and, per frame, the sprite-pixel -> world 2x3 affine."""

    label: int
    name: str
    sprite: Sprite
    affines: np.ndarray  # (T, 2, 3) float64

    @classmethod
    def of(cls, label: int, name: str, sprite: Sprite, frames: np.ndarray) -> "Layer":
        """From local->world frames (joint at the origin) and the sprite's origin pixel."""
        return cls(label, name, sprite, (to3(frames) @ sprite.to_local())[:, :2, :])


class Compositor:
    """Renders frame t of a clip: background image (world coordinates via `bg_affine`), layers
    in the given back-to-front order, all seen through a per-frame camera affine."""

    def __init__(self, background: np.ndarray, bg_affine: np.ndarray, layers: list[Layer],
                 size: tuple[int, int]):
        self.bg, self.bg_affine = background, np.asarray(bg_affine, float)
        self.layers = [l for l in layers if not l.sprite.empty]
        self.W, self.H = size
        for l in self.layers:
            h, w = l.sprite.rgba.shape[:2]
            l._corners = np.array([[-1, -1, 1], [w, -1, 1], [-1, h, 1], [w, h, 1]], float).T

    def render(self, t: int, camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(RGB float32 (H,W,3) in 0..255, labels uint8 (H,W))."""
        W, H = self.W, self.H
        cam3 = to3(camera)
        mb = (cam3 @ to3(self.bg_affine))[:2]
        if np.allclose(mb[:, :2], np.eye(2)) and np.allclose(mb[:, 2], np.round(mb[:, 2])):
            x, y = -int(round(mb[0, 2])), -int(round(mb[1, 2]))
            canvas = self.bg[y:y + H, x:x + W].astype(np.float32)
        else:
            canvas = cv2.warpAffine(self.bg, mb, (W, H), flags=cv2.INTER_LINEAR,
                                    borderMode=cv2.BORDER_REFLECT).astype(np.float32)
        labels = np.zeros((H, W), np.uint8)
        for layer in self.layers:
            m = (cam3 @ to3(layer.affines[t]))[:2]
            c = m @ layer._corners
            x0, y0 = max(int(np.floor(c[0].min())), 0), max(int(np.floor(c[1].min())), 0)
            x1, y1 = min(int(np.ceil(c[0].max())) + 1, W), min(int(np.ceil(c[1].max())) + 1, H)
            if x1 <= x0 or y1 <= y0:
                continue
            mr = m.copy()
            mr[0, 2] -= x0
            mr[1, 2] -= y0
            warped = cv2.warpAffine(layer.sprite.rgba, mr, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0, 0))
            alpha = warped[..., 3]
            on = alpha >= 128
            if not alpha.any():
                continue
            a = alpha.astype(np.float32)[..., None] * (1.0 / 255.0)
            roi = canvas[y0:y1, x0:x1]
            roi += (warped[..., :3].astype(np.float32) - roi) * a
            labels[y0:y1, x0:x1][on] = layer.label
        return canvas, labels
