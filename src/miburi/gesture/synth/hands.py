"""Hand shapes and the bag, drawn in out/down coordinates (wrist at the origin, fingers along +y,
thumb on the outward +x side) so one drawing serves both hands through mirroring."""

from __future__ import annotations

import numpy as np

from miburi.gesture.synth.sprite import Builder, Sprite
from miburi.gesture.synth.textures import fabric, smooth_noise

HAND_SHAPES = ("relaxed", "open", "fist", "point", "thumb", "cup", "pinch")


def _fingers(b: Builder, L: float, tex, *, lengths, spread: float, r: float) -> None:
    xs = (0.17, 0.06, -0.06, -0.17)  # index (next to the thumb) ... little finger
    for x, ln, k in zip(xs, lengths, (1.5, 0.5, -0.5, -1.5)):
        a = spread * k
        p0 = np.array([x * L, 0.42 * L])
        p1 = p0 + ln * L * np.array([np.sin(a), np.cos(a)])
        b.add(b.shape("capsule", p0, p1, r * L, 0.85 * r * L), tex)


def _fist(b: Builder, L: float, tex) -> None:
    b.add(b.shape("poly", [(-0.24 * L, 0), (0.24 * L, 0), (0.27 * L, 0.5 * L), (-0.25 * L, 0.5 * L)]), tex)
    for x in (0.17, 0.06, -0.06, -0.17):
        b.add(b.shape("ellipse", (x * L, 0.52 * L), (0.065 * L, 0.07 * L)), tex)
    for y in (0.38, 0.5):
        b.darken(b.shape("line", (-0.22 * L, y * L), (0.2 * L, y * L), max(1.0, 0.02 * L)), 0.25)


def draw_hand(shape: str, L: float, skin, rng: np.random.Generator, *, mirror: bool) -> Sprite:
    """A hand of length L pixels in the given shape (one of HAND_SHAPES)."""
    if shape not in HAND_SHAPES:
        raise ValueError(f"unknown hand shape {shape!r}")
    b = Builder((-0.5 * L, -0.1 * L, 0.65 * L, 1.05 * L))
    tex = np.clip(np.asarray(skin, np.float32) * (1 + 0.04 * smooth_noise(rng, b.h, b.w, 3)[..., None]), 0, 255)
    palm = [(-0.24 * L, 0), (0.22 * L, 0), (0.25 * L, 0.47 * L), (-0.24 * L, 0.47 * L)]
    thumb_r = 0.075 * L
    if shape == "open":
        b.add(b.shape("poly", palm), tex)
        _fingers(b, L, tex, lengths=(0.47, 0.53, 0.5, 0.4), spread=0.08, r=0.055)
        b.add(b.shape("capsule", (0.2 * L, 0.12 * L), (0.5 * L, 0.36 * L), thumb_r, 0.06 * L), tex)
    elif shape == "relaxed":
        b.add(b.shape("poly", palm), tex)
        _fingers(b, L, tex, lengths=(0.38, 0.42, 0.4, 0.33), spread=0.0, r=0.058)
        b.add(b.shape("capsule", (0.2 * L, 0.1 * L), (0.3 * L, 0.4 * L), thumb_r, 0.06 * L), tex)
    elif shape == "fist":
        _fist(b, L, tex)
        b.add(b.shape("capsule", (0.24 * L, 0.2 * L), (0.02 * L, 0.42 * L), thumb_r, 0.065 * L), tex)
    elif shape == "point":
        _fist(b, L, tex)
        b.add(b.shape("capsule", (0.16 * L, 0.45 * L), (0.17 * L, 1.0 * L), 0.058 * L, 0.05 * L), tex)
        b.add(b.shape("capsule", (0.24 * L, 0.2 * L), (0.05 * L, 0.4 * L), thumb_r, 0.065 * L), tex)
    elif shape == "thumb":
        _fist(b, L, tex)
        b.add(b.shape("capsule", (0.2 * L, 0.22 * L), (0.6 * L, 0.14 * L), 0.08 * L, 0.07 * L), tex)
    elif shape == "cup":
        b.add(b.shape("poly", palm[:2] + [(0.25 * L, 0.4 * L), (-0.24 * L, 0.4 * L)]), tex)
        b.add(b.shape("ellipse", (0.0, 0.62 * L), (0.2 * L, 0.2 * L), 0, 150, 420, thickness=0.16 * L), tex)
        b.add(b.shape("capsule", (0.2 * L, 0.15 * L), (0.38 * L, 0.55 * L), thumb_r, 0.06 * L), tex)
    elif shape == "pinch":
        b.add(b.shape("poly", palm[:2] + [(0.22 * L, 0.5 * L), (0.1 * L, 0.95 * L), (0.02 * L, 0.95 * L),
                                          (-0.24 * L, 0.5 * L)]), tex)
        b.add(b.shape("capsule", (0.22 * L, 0.15 * L), (0.09 * L, 0.92 * L), thumb_r, 0.05 * L), tex)
        for y in (0.55, 0.7):
            b.darken(b.shape("line", (-0.15 * L, y * L), (0.12 * L, (y + 0.1) * L), max(1.0, 0.02 * L)), 0.2)
    return b.finish(mirror=mirror, ambient=0.55)


def draw_bag(rng: np.random.Generator, *, width: float, height: float, handle: float, unit: float) -> Sprite:
    """A handbag hanging from its handle top (the local origin, where the hand grips it)."""
    hw = width / 2
    b = Builder((-hw - 2, -2, hw + 2, handle + height + 2))
    base = rng.uniform(40, 200, 3) * np.array(rng.choice([(1, 0.7, 0.5), (0.6, 0.6, 0.7), (0.5, 0.8, 0.6)]))
    tex = fabric(rng, b.h, b.w, base=base, unit=unit, kind=str(rng.choice(["plain", "noise", "stripes"])))
    b.add(b.shape("ellipse", (0.0, handle), (0.42 * width, handle), 0, 180, 360,
                  thickness=max(2.0, 0.1 * handle)), base * 0.6)
    body = [(-hw, handle), (hw, handle), (hw * 1.08, handle + height), (-hw * 1.08, handle + height)]
    b.add(b.shape("poly", body), tex)
    b.darken(b.shape("line", (-hw * 0.9, handle + 0.3 * height), (hw * 0.9, handle + 0.3 * height),
                     max(1.0, 0.03 * height)), 0.35)
    return b.finish(ambient=0.6)
