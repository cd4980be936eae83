"""The camera: a hand-held-like global similarity transform per frame (part of the geometric
ground truth), and the photometric pass (lighting drift, defocus blur, sensor noise), which
changes pixels but not the flow. `--clean` turns all of it off."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


def shake(rng: np.random.Generator, times: np.ndarray, size: tuple[int, int], *,
          amount: float = 1.0) -> np.ndarray:
    """(T,2,3) world->image similarities about the frame centre: a few slow random sinusoids
    (0.2-2 Hz) of about a degree of rotation, 1 % zoom and 0.5 % of the width in translation."""
    W, H = size
    T = len(times)

    def wave(a: float) -> np.ndarray:
        v = np.zeros(T)
        for _ in range(3):
            f, ph = rng.uniform(0.2, 2.0), rng.uniform(0, 2 * np.pi)
            v += rng.normal(0, a / 2) * np.sin(2 * np.pi * f * times + ph)
        return v

    ang = wave(np.deg2rad(0.6) * amount)
    scale = 1 + wave(0.008 * amount)
    tx, ty = wave(0.005 * W * amount), wave(0.005 * W * amount)
    c, s = np.cos(ang) * scale, np.sin(ang) * scale
    cx, cy = (W - 1) / 2, (H - 1) / 2
    m = np.zeros((T, 2, 3))
    m[:, 0, 0], m[:, 0, 1], m[:, 1, 0], m[:, 1, 1] = c, -s, s, c
    m[:, 0, 2] = cx - c * cx + s * cy + tx
    m[:, 1, 2] = cy - s * cx - c * cy + ty
    return m


def still(n: int) -> np.ndarray:
    return np.repeat(np.array([[[1.0, 0, 0], [0, 1.0, 0]]]), n, 0)


@dataclass
class Photometric:
    """Per-clip lighting drift, blur and noise; `apply` turns a float render into uint8."""

    gain: np.ndarray        # (T,) brightness over time (drift, flicker)
    vignette: np.ndarray    # (H, W, 3) static falloff times a colour tint
    blur: float             # Gaussian sigma in pixels (0 = none)
    noise: float            # sensor noise sigma in grey levels
    bank: np.ndarray        # (H+16, W+16, 3) float32 noise drawn once per clip
    rng: np.random.Generator

    @classmethod
    def sample(cls, rng: np.random.Generator, times: np.ndarray, size: tuple[int, int]) -> "Photometric":
        W, H = size
        drift = 1 + rng.uniform(-0.12, 0.12) * np.sin(2 * np.pi * rng.uniform(0.05, 0.3) * times + rng.uniform(0, 6.3))
        flicker = 1 + (rng.uniform(0, 0.03) if rng.random() < 0.3 else 0) * np.sin(2 * np.pi * 7.0 * times)
        tint = 1 + rng.uniform(-0.06, 0.06, 3)
        gain = drift * flicker * rng.uniform(0.85, 1.1)
        yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
        r2 = ((xx - W / 2) / W) ** 2 + ((yy - H / 2) / H) ** 2
        vig = ((1 - rng.uniform(0.1, 0.35) * r2 / 0.5)[..., None] * tint).astype(np.float32)
        # from the clip's stream, not cv2.randn: OpenCV's global RNG would make bytes depend on
        # which clips a worker rendered before
        bank = rng.standard_normal((H + 16, W + 16, 3), dtype=np.float32)
        return cls(gain.astype(np.float32), vig, float(rng.uniform(0.0, 1.0) * W / 640),
                   float(rng.uniform(1.0, 4.0)), bank, rng)

    def apply(self, img: np.ndarray, t: int) -> np.ndarray:
        """cv2 arithmetic throughout: this runs on every frame at full size."""
        H, W = img.shape[:2]
        out = cv2.multiply(img, self.vignette, scale=float(self.gain[t]))
        if self.blur > 0.3:
            out = cv2.GaussianBlur(out, (0, 0), self.blur)
        dy, dx = self.rng.integers(0, 17, 2)
        out = cv2.scaleAdd(self.bank[dy:dy + H, dx:dx + W], self.noise, out)
        return to_uint8(out)


def to_uint8(img: np.ndarray) -> np.ndarray:
    """Round and saturate float 0..255 to uint8 (cv2: several times faster than numpy)."""
    return cv2.convertScaleAbs(cv2.max(img, 0.0))
