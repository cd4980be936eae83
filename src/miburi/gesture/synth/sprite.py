"""A sprite is an RGBA image of one rigid part plus the pixel where its local origin (the joint)
lies; `Builder` draws anti-aliased shapes in local coordinates so part code reads like geometry."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from miburi.gesture.synth.textures import dome_shading, rgba

_SHIFT = 4  # cv2 sub-pixel bits
_ONE = 1 << _SHIFT


@dataclass
class Sprite:
    rgba: np.ndarray              # (h, w, 4) uint8, colour not premultiplied
    origin: tuple[float, float]   # sprite pixel of the local (0, 0)

    @property
    def empty(self) -> bool:
        return self.rgba.size == 0 or not self.rgba[..., 3].any()

    def to_local(self) -> np.ndarray:
        """3x3 matrix taking sprite pixels to local coordinates."""
        return np.array([[1, 0, -self.origin[0]], [0, 1, -self.origin[1]], [0, 0, 1]], float)


class Builder:
    """Draw in local coordinates inside a box; `finish()` returns the Sprite (mirrored if asked).

    Each `add` paints a shape with a flat colour or a texture function and extends the alpha."""

    def __init__(self, box: tuple[float, float, float, float], *, pad: int = 2):
        x0, y0, x1, y1 = box
        self.ox, self.oy = pad - x0, pad - y0
        self.w, self.h = int(np.ceil(x1 - x0)) + 2 * pad + 1, int(np.ceil(y1 - y0)) + 2 * pad + 1
        self.color = np.zeros((self.h, self.w, 3), np.float32)
        self.alpha = np.zeros((self.h, self.w), np.uint8)

    def _pt(self, p) -> tuple[int, int]:
        return int(round((p[0] + self.ox) * _ONE)), int(round((p[1] + self.oy) * _ONE))

    def shape(self, kind: str, *args, thickness: float = -1) -> np.ndarray:
        m = np.zeros((self.h, self.w), np.uint8)
        th = -1 if thickness < 0 else max(1, int(round(thickness)))
        if kind == "poly":
            pts = np.array([self._pt(p) for p in args[0]], np.int32)
            if th < 0:
                cv2.fillPoly(m, [pts], 255, cv2.LINE_AA, _SHIFT)
            else:
                cv2.polylines(m, [pts], False, 255, th, cv2.LINE_AA, _SHIFT)
        elif kind == "ellipse":  # center, (ax, ay), angle_deg[, start, end]
            c, ax, ang = args[0], args[1], args[2] if len(args) > 2 else 0.0
            a0, a1 = (args[3], args[4]) if len(args) > 4 else (0, 360)
            axes = (max(1, int(round(ax[0] * _ONE))), max(1, int(round(ax[1] * _ONE))))
            cv2.ellipse(m, self._pt(c), axes, ang, a0, a1, 255, th, cv2.LINE_AA, _SHIFT)
        elif kind == "capsule":  # p0, p1, r0, r1
            p0, p1, r0, r1 = (np.asarray(args[0], float), np.asarray(args[1], float), args[2], args[3])
            d = p1 - p0
            n = np.array([-d[1], d[0]]) / (np.linalg.norm(d) + 1e-9)
            quad = [p0 + n * r0, p1 + n * r1, p1 - n * r1, p0 - n * r0]
            cv2.fillPoly(m, [np.array([self._pt(q) for q in quad], np.int32)], 255, cv2.LINE_AA, _SHIFT)
            for c, r in ((p0, r0), (p1, r1)):
                cv2.circle(m, self._pt(c), max(1, int(round(r * _ONE))), 255, -1, cv2.LINE_AA, _SHIFT)
        elif kind == "line":  # p0, p1, width
            cv2.line(m, self._pt(args[0]), self._pt(args[1]), 255, max(1, int(round(args[2]))), cv2.LINE_AA, _SHIFT)
        else:
            raise ValueError(kind)
        return m

    def add(self, mask: np.ndarray, fill, *, opaque: bool = True) -> np.ndarray:
        """Paint `fill` (RGB triple or (h,w,3) array) where `mask`; extend alpha if `opaque`."""
        a = (mask.astype(np.float32) / 255.0)[..., None]
        f = np.asarray(fill, np.float32)
        self.color = self.color * (1 - a) + f * a
        if opaque:
            self.alpha = np.maximum(self.alpha, mask)
        return mask

    def darken(self, mask: np.ndarray, amount: float) -> None:
        """Crease lines and shadows on the existing colour."""
        a = (mask.astype(np.float32) / 255.0)[..., None] * amount
        self.color *= 1 - a

    def finish(self, *, mirror: bool = False, ambient: float | None = None) -> Sprite:
        """Mirror (for the image-left side), then shade, so light always comes from one side."""
        color, alpha, ox = self.color, self.alpha, self.ox
        if mirror:
            color, alpha, ox = color[:, ::-1], alpha[:, ::-1], self.w - 1 - self.ox
        alpha = np.ascontiguousarray(alpha)
        if ambient is not None:
            color = color * dome_shading(alpha, ambient=ambient)[..., None]
        return Sprite(rgba(color, alpha), (float(ox), float(self.oy)))
