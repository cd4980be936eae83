"""Render one FlyingChairs-style pair with exact ground-truth flow.

FlyingChairs cannot be downloaded here, so we make pairs the same way: a textured background and
textured objects, each layer moved by its own random 2-D affine. Layers live in frame-1
coordinates: layer k's texture is placed by ``P_k`` (texture -> frame 1) and moved by ``A_k``
(frame 1 -> frame 2). Both frames are rendered by ``cv2.warpAffine`` with exactly ``P_k`` and
``A_k @ P_k``, so the flow of a frame-1 pixel x is ``A_k x - x`` for the front-most layer k
covering x — occluded pixels included, as in Chairs.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np

from miburi.flow.data.textures import random_shape, random_texture
from miburi.flow.io import read_image

_PAD = 2  # empty border round each object patch so bilinear sampling fades alpha to zero
_BG_MARGIN = 32  # background texture extends past the frame; reflection covers the rest


@dataclass
class RenderedPair:
    """Frames as uint8 (H,W,3) RGB, flow float32 (H,W,2); layer ids (0 = background) per frame."""

    img1: np.ndarray
    img2: np.ndarray
    flow: np.ndarray
    layers1: np.ndarray
    layers2: np.ndarray


def pair_rng(seed: int, index: int) -> np.random.Generator:
    """Pair `index`'s generator depends only on (seed, index): results ignore worker count."""
    return np.random.default_rng([int(seed), int(index)])


def _affine(*, angle: float, scale: float, tx: float, ty: float, centre) -> np.ndarray:
    """3x3 rotation+scale about `centre` (radians), then translation."""
    c, s = scale * np.cos(angle), scale * np.sin(angle)
    cx, cy = centre
    return np.array([[c, -s, cx - c * cx + s * cy + tx],
                     [s, c, cy - s * cx - c * cy + ty],
                     [0.0, 0.0, 1.0]])


def _sample_motion(rng: np.random.Generator, centre, *, unit: float, rot_sd: float,
                   scale_sd: float, small: float, large: float) -> np.ndarray:
    """A motion with Chairs' shape: mostly a few pixels, a heavy tail up to ~`large` px."""
    if rng.random() < 0.75:
        mag = rng.exponential(small)
    else:
        mag = rng.uniform(small, large)
    direction = rng.uniform(0, 2 * np.pi)
    return _affine(angle=rng.normal(0, rot_sd), scale=float(np.exp(rng.normal(0, scale_sd))),
                   tx=unit * mag * np.cos(direction), ty=unit * mag * np.sin(direction),
                   centre=centre)


@functools.lru_cache(maxsize=16)
def _load_image(path: str) -> np.ndarray:
    """Decoded once per worker: a pair crops several layers from a handful of images."""
    return read_image(path)


def _crop_texture(rng: np.random.Generator, images: Sequence[str], h: int, w: int) -> np.ndarray:
    """A random crop of a random image, resized to (h, w), as float RGB."""
    img = _load_image(images[int(rng.integers(0, len(images)))])
    ih, iw = img.shape[:2]
    zoom = min(rng.uniform(0.5, 2.0), ih / h, iw / w)
    ch, cw = max(1, int(h * zoom)), max(1, int(w * zoom))
    y0, x0 = int(rng.integers(0, ih - ch + 1)), int(rng.integers(0, iw - cw + 1))
    crop = cv2.resize(img[y0:y0 + ch, x0:x0 + cw], (w, h), interpolation=cv2.INTER_AREA)
    return crop.astype(np.float32) / 255.0


def _texture(rng, images, h, w) -> np.ndarray:
    return _crop_texture(rng, images, h, w) if images else random_texture(rng, h, w)


def _warp_roi(rgba: np.ndarray, m: np.ndarray, width: int, height: int):
    """Warp an object patch by 3x3 `m` into the frame, only over its bounding box (for speed)."""
    ph, pw = rgba.shape[:2]
    corners = np.array([[-1, -1, 1], [pw, -1, 1], [-1, ph, 1], [pw, ph, 1]], float) @ m.T
    x0, y0 = np.floor(corners[:, :2].min(0)).astype(int) - 1
    x1, y1 = np.ceil(corners[:, :2].max(0)).astype(int) + 2
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, width), min(y1, height)
    if x1 <= x0 or y1 <= y0:
        return None
    shifted = np.array([[1, 0, -x0], [0, 1, -y0], [0, 0, 1]], float) @ m
    out = cv2.warpAffine(rgba, shifted[:2], (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0, 0))
    return (slice(y0, y1), slice(x0, x1)), out.reshape(y1 - y0, x1 - x0, 4)


def _affine_flow(a: np.ndarray, ys: slice, xs: slice) -> np.ndarray:
    """A(x) - x over a box of frame-1 pixels, as float32 (h, w, 2)."""
    y = np.arange(ys.start, ys.stop, dtype=np.float64)[:, None]
    x = np.arange(xs.start, xs.stop, dtype=np.float64)[None, :]
    flow = np.empty((len(y), x.shape[1], 2), np.float32)
    flow[..., 0] = (a[0, 0] - 1) * x + a[0, 1] * y + a[0, 2]
    flow[..., 1] = a[1, 0] * x + (a[1, 1] - 1) * y + a[1, 2]
    return flow


def render_pair(rng: np.random.Generator, *, width: int = 512, height: int = 384,
                photometric: bool = False, images: Sequence[str] = ()) -> RenderedPair:
    """Draw a scene from `rng` and render both frames, the exact flow and per-pixel layer ids.

    `photometric` adds a mild global brightness/contrast change to frame 2 (the only
    departure from brightness constancy); `images` replaces procedural textures by crops.
    """
    unit = np.hypot(width, height) / 640.0  # motion scales with the frame; 1.0 at 512x384
    centre = (width / 2.0, height / 2.0)
    # background: a texture a little larger than the frame, placed by P, moved by A
    bh, bw = height + 2 * _BG_MARGIN, width + 2 * _BG_MARGIN
    bg = _texture(rng, images, bh, bw)
    p_bg = np.array([[1, 0, -_BG_MARGIN], [0, 1, -_BG_MARGIN], [0, 0, 1]], float)
    a_bg = _sample_motion(rng, centre, unit=unit, rot_sd=np.radians(2.5), scale_sd=0.04,
                          small=3.0, large=30.0)
    frames, layer_maps = [], []
    for a in (np.eye(3), a_bg):
        frames.append(cv2.warpAffine(bg, (a @ p_bg)[:2], (width, height), flags=cv2.INTER_LINEAR,
                                     borderMode=cv2.BORDER_REFLECT_101))
        layer_maps.append(np.zeros((height, width), np.uint8))
    flow = _affine_flow(a_bg, slice(0, height), slice(0, width))

    short = min(width, height)
    for k in range(1, int(rng.integers(4, 13)) + 1):
        side = rng.uniform(0.2, 0.6) * short
        aspect = float(np.exp(rng.normal(0, 0.3)))
        h, w = max(4, int(side / np.sqrt(aspect))), max(4, int(side * np.sqrt(aspect)))
        rgba = np.empty((h + 2 * _PAD, w + 2 * _PAD, 4), np.float32)
        rgba[..., :3] = _texture(rng, images, h + 2 * _PAD, w + 2 * _PAD)
        rgba[..., 3] = np.pad(random_shape(rng, h, w), _PAD)
        pos = (rng.uniform(0.0, 1.0) * width, rng.uniform(0.0, 1.0) * height)
        place = _affine(angle=rng.uniform(0, 2 * np.pi), scale=1.0, tx=pos[0] - (w / 2 + _PAD),
                        ty=pos[1] - (h / 2 + _PAD), centre=(w / 2 + _PAD, h / 2 + _PAD))
        a_obj = _sample_motion(rng, pos, unit=unit, rot_sd=np.radians(7), scale_sd=0.08,
                               small=5.0, large=45.0)
        for f, a in enumerate((np.eye(3), a_obj)):
            warped = _warp_roi(rgba, a @ place, width, height)
            if warped is None:
                continue
            roi, out = warped
            alpha, region = out[..., 3:], frames[f][roi]
            region += (out[..., :3] - region) * alpha  # "over" compositing, in place
            cover = alpha[..., 0] >= 0.5
            layer_maps[f][roi][cover] = k
            if f == 0:
                flow[roi][cover] = _affine_flow(a_obj, *roi)[cover]

    if photometric:
        gain, bias = float(np.exp(rng.normal(0, 0.04))), rng.normal(0, 0.015, 3)
        frames[1] = (frames[1] - 0.5) * gain + 0.5 + bias.astype(np.float32)
    img1, img2 = (np.round(np.clip(f, 0, 1) * 255).astype(np.uint8) for f in frames)
    return RenderedPair(img1=img1, img2=img2, flow=flow, layers1=layer_maps[0],
                        layers2=layer_maps[1])
