"""Frame strip of every gesture of the synthetic MIBURI generator (docs/img/gestures_strip.png).

One row per gesture, `--frames` frames spread over the gesture interval, rendered directly (no
video round trip) for one user. Usage:
    .venv/bin/python bench/make_gesture_strip.py [--out docs/img/gestures_strip.png] [--user 1]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from miburi.flow.io import write_image
from miburi.gesture.layout import GESTURES
from miburi.gesture.synth.clip import ClipScene, ClipSpec


def _fit(img: np.ndarray, w: int, h: int) -> np.ndarray:
    """Resize keeping the aspect ratio, letterboxed in grey."""
    k = min(w / img.shape[1], h / img.shape[0])
    small = cv2.resize(img, (max(1, round(img.shape[1] * k)), max(1, round(img.shape[0] * k))),
                       interpolation=cv2.INTER_AREA)
    out = np.full((h, w, 3), 96, np.uint8)
    y, x = (h - small.shape[0]) // 2, (w - small.shape[1]) // 2
    out[y:y + small.shape[0], x:x + small.shape[1]] = small
    return out


def strip(*, user: int, seed: int, size: tuple[int, int], frames: int, thumb: int, clean: bool,
          gestures=GESTURES, label_w: int = 110, crop: bool = True) -> np.ndarray:
    rows = []
    for g in gestures:
        scene = ClipScene(ClipSpec(g, user, 1, seed=seed, size=size, fps=15.0, clean=clean))
        s, e = scene.interval
        pick = set(np.linspace(s - 1, e - 1, frames).round().astype(int).tolist())
        shots = [(img, lab) for t, (img, lab) in enumerate(scene.frames()) if t in pick]
        imgs = [im for im, _ in shots]
        if crop:  # the union of the person's (and bag's) boxes, padded: gestures stay legible
            ys, xs = np.nonzero(np.any([np.isin(lab, list(range(1, 21))) for _, lab in shots], 0))
            pad = int(0.06 * size[1])
            y0, y1 = max(ys.min() - pad, 0), min(ys.max() + pad, size[1])
            cx, half = (xs.min() + xs.max()) // 2, max((xs.max() - xs.min()) // 2 + pad, int(0.4 * (y1 - y0)))
            x0, x1 = max(cx - half, 0), min(cx + half, size[0])
            imgs = [im[y0:y1, x0:x1] for im in imgs]
        th = int(round(thumb * (1.25 if crop else size[1] / size[0])))
        cells = [_fit(im, thumb, th) for im in imgs]
        label = np.full((th, label_w, 3), 255, np.uint8)
        cv2.putText(label, g, (4, th // 2 + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
        rows.append(np.concatenate([label] + cells, 1))
    return np.concatenate(rows, 0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/img/gestures_strip.png")
    ap.add_argument("--user", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--size", default="320x240")
    ap.add_argument("--frames", type=int, default=6)
    ap.add_argument("--thumb", type=int, default=100, help="thumbnail width in pixels")
    ap.add_argument("--clean", action="store_true")
    ap.add_argument("--gestures", help="comma-separated subset")
    ap.add_argument("--colors", type=int, default=96, help="palette PNG with this many colours (0 = RGB)")
    a = ap.parse_args()
    w, h = (int(v) for v in a.size.lower().split("x"))
    gs = tuple(a.gestures.split(",")) if a.gestures else GESTURES
    img = strip(user=a.user, seed=a.seed, size=(w, h), frames=a.frames, thumb=a.thumb, clean=a.clean, gestures=gs)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    if a.colors:  # a palette keeps the docs image small
        from PIL import Image

        Image.fromarray(img).quantize(a.colors, dither=Image.Dither.NONE).save(a.out, optimize=True)
    else:
        write_image(a.out, img)
    print(f"wrote {a.out} ({img.shape[1]}x{img.shape[0]})")


if __name__ == "__main__":
    main()
