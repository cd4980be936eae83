"""Procedural textures and shading for sprites.

Textures are baked into each part's sprite (they move rigidly with it), so brightness constancy
holds exactly along the ground-truth flow; only the optional lighting/noise pass breaks it.
"""

from __future__ import annotations

import cv2
import numpy as np

RGB = tuple[int, int, int]


def smooth_noise(rng: np.random.Generator, h: int, w: int, cell: float) -> np.ndarray:
    """Value noise in [-1, 1] with features about `cell` pixels wide."""
    gh, gw = max(2, int(h / cell) + 2), max(2, int(w / cell) + 2)
    grid = rng.uniform(-1, 1, (gh, gw)).astype(np.float32)
    return cv2.resize(grid, (w, h), interpolation=cv2.INTER_CUBIC).clip(-1, 1)


def jitter_color(rng: np.random.Generator, c, amount: float = 20) -> np.ndarray:
    return np.clip(np.asarray(c, np.float32) + rng.uniform(-amount, amount, 3), 0, 255)


def random_color(rng: np.random.Generator, *, sat: tuple[float, float] = (0.2, 0.8),
                 val: tuple[float, float] = (60, 230)) -> np.ndarray:
    hsv = np.uint8([[[rng.integers(0, 180), int(255 * rng.uniform(*sat)), int(rng.uniform(*val))]]])
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0].astype(np.float32)


def stripes(h: int, w: int, *, period: float, angle: float, c1, c2, duty: float = 0.5) -> np.ndarray:
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    phase = (xx * np.cos(angle) + yy * np.sin(angle)) / period
    m = ((phase % 1.0) < duty)[..., None]
    return np.where(m, np.asarray(c1, np.float32), np.asarray(c2, np.float32))


def checks(h: int, w: int, *, cell: float, c1, c2, angle: float = 0.0) -> np.ndarray:
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    u = (xx * np.cos(angle) + yy * np.sin(angle)) / cell
    v = (-xx * np.sin(angle) + yy * np.cos(angle)) / cell
    m = ((np.floor(u) + np.floor(v)) % 2 == 0)[..., None]
    return np.where(m, np.asarray(c1, np.float32), np.asarray(c2, np.float32))


def fabric(rng: np.random.Generator, h: int, w: int, *, base=None, unit: float = 10.0,
           kind: str | None = None) -> np.ndarray:
    """A clothing texture (float32 RGB): plain, stripes, checks or blotchy noise, plus weave grain.

    `unit` is a length in pixels (a few percent of body height) that sets the pattern scale."""
    base = random_color(rng) if base is None else np.asarray(base, np.float32)
    other = np.clip(base * rng.uniform(0.45, 0.8) + rng.uniform(-30, 30, 3), 0, 255)
    kind = kind or str(rng.choice(["plain", "stripes", "checks", "noise"], p=[0.25, 0.3, 0.25, 0.2]))
    if kind == "stripes":
        tex = stripes(h, w, period=unit * rng.uniform(0.8, 2.0), angle=float(rng.choice([0, np.pi / 2, rng.uniform(0, np.pi)])),
                      c1=base, c2=other, duty=rng.uniform(0.3, 0.7))
    elif kind == "checks":
        tex = checks(h, w, cell=unit * rng.uniform(0.8, 1.8), c1=base, c2=other, angle=rng.uniform(-0.3, 0.3))
    elif kind == "noise":
        n = smooth_noise(rng, h, w, unit * rng.uniform(0.8, 2.0))[..., None]
        tex = base + (other - base) * (0.5 + 0.5 * n)
    else:
        tex = np.broadcast_to(base, (h, w, 3)).copy()
    grain = smooth_noise(rng, h, w, max(1.5, unit / 6))[..., None] * 10
    return np.clip(tex + grain, 0, 255).astype(np.float32)


def skin_texture(rng: np.random.Generator, h: int, w: int, tone, unit: float) -> np.ndarray:
    n = smooth_noise(rng, h, w, max(2.0, unit))[..., None]
    return np.clip(np.asarray(tone, np.float32) * (1 + 0.05 * n), 0, 255).astype(np.float32)


_LIGHT = np.array([-0.35, -0.55, 0.76], np.float32)  # from the upper left, towards the scene


def dome_shading(mask: np.ndarray, *, ambient: float = 0.5, light=_LIGHT) -> np.ndarray:
    """Lambert shading of a pillow-shaped height field built from the mask's distance transform.

    Works for any silhouette (capsules become cylinders, ellipses domes) and costs one
    distance transform per sprite, done once per clip. Returns a float32 multiplier."""
    m = (mask > 127).astype(np.uint8)
    if not m.any():
        return np.full(mask.shape, ambient, np.float32)
    d = cv2.distanceTransform(m, cv2.DIST_L2, 3)
    r = max(float(d.max()), 1.0)
    z = np.sqrt(np.clip(1 - (1 - d / r) ** 2, 0, 1)) * r
    z = cv2.GaussianBlur(z, (0, 0), max(0.7, r / 8))
    gx = cv2.Sobel(z, cv2.CV_32F, 1, 0, ksize=3) / 8
    gy = cv2.Sobel(z, cv2.CV_32F, 0, 1, ksize=3) / 8
    inv = 1.0 / np.sqrt(gx * gx + gy * gy + 1)
    lam = np.clip((-gx * light[0] - gy * light[1] + light[2]) * inv, 0, 1)
    shade = ambient + (1 - ambient) * lam
    return np.where(m > 0, shade, ambient + 0.5 * (1 - ambient)).astype(np.float32)


def vertical_gradient(h: int, w: int, top: float, bottom: float) -> np.ndarray:
    return np.linspace(top, bottom, h, dtype=np.float32)[:, None].repeat(w, 1)


def rgba(color: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Pack float RGB and a uint8 mask into a uint8 RGBA sprite."""
    out = np.empty(mask.shape + (4,), np.uint8)
    out[..., :3] = np.clip(color, 0, 255)
    out[..., 3] = mask
    return out
