"""Procedural textures and soft-edged shapes for the synthetic FlyingChairs-style generator.

Flow networks learn from texture: every layer needs detail at several scales (so matching is
well posed) and varied colour statistics (so the network does not learn one palette). All
functions draw from the passed ``numpy.random.Generator`` only, so a pair is reproducible
from its seed. Images are float32 RGB in [0, 1]; alpha masks are float32 in [0, 1].
"""

from __future__ import annotations

import cv2
import numpy as np

Rng = np.random.Generator


def value_noise(rng: Rng, h: int, w: int, *, octaves: int = 5, base: int = 64,
                persistence: float = 0.55) -> np.ndarray:
    """Multi-octave value noise in [0, 1]: smooth blobs at `base` px down to fine grain.

    Built coarse to fine (upsample the sum 2x, add the next octave's lattice), so the cost is
    about one full-size resize however many octaves there are.
    """
    cell = float(base)
    acc = rng.random((max(2, int(h / cell) + 2), max(2, int(w / cell) + 2)), dtype=np.float32)
    amp, total = persistence, 1.0
    for _ in range(octaves - 1):
        if cell / 2 < 1.5:
            break
        cell /= 2
        acc = cv2.resize(acc, (2 * acc.shape[1], 2 * acc.shape[0]), interpolation=cv2.INTER_CUBIC)
        acc += amp * rng.random(acc.shape, dtype=np.float32)
        total += amp
        amp *= persistence
    out = cv2.resize(acc, (w, h), interpolation=cv2.INTER_CUBIC) / total
    lo, hi = float(out.min()), float(out.max())
    return (out - lo) / max(hi - lo, 1e-6)


def _palette(rng: Rng, n: int) -> np.ndarray:
    """`n` random colours, biased away from grey so layers are distinguishable."""
    hsv = np.stack([rng.random(n), rng.uniform(0.2, 1.0, n), rng.uniform(0.15, 1.0, n)], 1)
    hsv = (hsv * [179, 255, 255]).astype(np.uint8)[None]
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0].astype(np.float32) / 255.0


def _ramp(t: np.ndarray, colours: np.ndarray) -> np.ndarray:
    """Map a [0, 1] scalar field through a piecewise-linear colour ramp (a 1024-entry table)."""
    xs, levels = np.linspace(0.0, 1.0, len(colours)), np.linspace(0.0, 1.0, 1024)
    lut = np.stack([np.interp(levels, xs, colours[:, c]) for c in range(3)], -1).astype(np.float32)
    return lut[np.clip(t * 1023 + 0.5, 0, 1023).astype(np.int32)]


def _coords(rng: Rng, h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel grid rotated by a random angle, for oriented patterns."""
    th = rng.uniform(0, np.pi)
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    return x * np.cos(th) + y * np.sin(th), -x * np.sin(th) + y * np.cos(th)


def _stripes(rng: Rng, h: int, w: int) -> np.ndarray:
    u, _ = _coords(rng, h, w)
    wobble = value_noise(rng, h, w, octaves=3, base=48) * rng.uniform(0, 12)
    return 0.5 + 0.5 * np.sin((u + wobble) * (2 * np.pi / rng.uniform(16, 64)))


def _checkers(rng: Rng, h: int, w: int) -> np.ndarray:
    u, v = _coords(rng, h, w)
    p = 2 * np.pi / rng.uniform(16, 64)
    return np.clip(0.5 + 0.8 * np.sin(u * p) * np.sin(v * p), 0, 1)


def _blobs(rng: Rng, h: int, w: int) -> np.ndarray:
    field = np.zeros((h, w), np.float32)
    for _ in range(int(rng.integers(6, 30))):
        c = (int(rng.integers(0, w)), int(rng.integers(0, h)))
        r = int(rng.integers(2, max(3, min(h, w) // 5)))
        cv2.circle(field, c, r, float(rng.random()), -1, cv2.LINE_AA)
    return cv2.GaussianBlur(field, (0, 0), rng.uniform(0.5, 3.0))


def _gradient(rng: Rng, h: int, w: int) -> np.ndarray:
    u, _ = _coords(rng, h, w)
    return (u - u.min()) / max(float(np.ptp(u)), 1e-6)


_PATTERNS = (_stripes, _checkers, _blobs, _gradient)


def random_texture(rng: Rng, h: int, w: int) -> np.ndarray:
    """A float32 (h, w, 3) texture: a random pattern blended with noise and fine grain."""
    noise = value_noise(rng, h, w, base=int(rng.integers(8, 96)))
    kind = int(rng.integers(0, len(_PATTERNS) + 1))  # the last index is plain noise
    t = noise if kind == len(_PATTERNS) else _PATTERNS[kind](rng, h, w)
    mix = rng.uniform(0.0, 0.5) if kind < len(_PATTERNS) else 0.0
    t = (1 - mix) * t + mix * noise
    img = _ramp(np.clip(t, 0, 1), _palette(rng, int(rng.integers(2, 5))))
    # per-channel grain keeps even flat ramps matchable
    grain = value_noise(rng, h, w, octaves=2, base=3) - 0.5
    img += rng.uniform(0.01, 0.06) * grain[..., None]
    # a camera's optics band-limit real images; without this, near-Nyquist stripes make
    # resampling (not the flow) the dominant source of frame-to-frame difference
    return np.clip(cv2.GaussianBlur(img, (0, 0), 0.7), 0, 1)


def random_shape(rng: Rng, h: int, w: int) -> np.ndarray:
    """A soft-edged (anti-aliased) alpha mask filling most of an (h, w) patch."""
    kind = int(rng.integers(0, 3))
    cx, cy = w / 2, h / 2
    if kind == 2:  # blobby: noise-perturbed ellipse; always contains the centre, stays inside
        y, x = np.mgrid[0:h, 0:w].astype(np.float32)
        r = ((x - cx) / (0.5 * w)) ** 2 + ((y - cy) / (0.5 * h)) ** 2
        f = 0.5 + 0.5 * value_noise(rng, h, w, octaves=2, base=max(4, min(h, w) // 3)) - r
        gy, gx = np.gradient(f)
        # f / |grad f| is the signed distance to the edge in pixels: a one-pixel soft ramp
        alpha = np.clip(0.5 + f / (np.sqrt(gx ** 2 + gy ** 2) + 1e-6), 0, 1).astype(np.float32)
        alpha[r >= 1] = 0
        return alpha
    mask = np.zeros((h, w), np.uint8)
    shift = 4  # sub-pixel vertex positions for smooth anti-aliased edges
    s = 1 << shift
    if kind == 1:
        axes = (int(0.5 * w * rng.uniform(0.6, 0.98) * s), int(0.5 * h * rng.uniform(0.6, 0.98) * s))
        cv2.ellipse(mask, (int(cx * s), int(cy * s)), axes, float(rng.uniform(0, 180)),
                    0, 360, 255, -1, cv2.LINE_AA, shift)
    else:  # star-convex random polygon
        n = int(rng.integers(3, 12))
        ang = np.sort(rng.uniform(0, 2 * np.pi, n))
        rad = rng.uniform(0.35, 0.98, n)
        pts = np.stack([cx + np.cos(ang) * rad * 0.5 * w, cy + np.sin(ang) * rad * 0.5 * h], 1)
        cv2.fillPoly(mask, [np.round(pts * s).astype(np.int32)], 255, cv2.LINE_AA, shift)
    return mask.astype(np.float32) / 255.0
