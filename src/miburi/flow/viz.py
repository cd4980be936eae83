"""Middlebury colour coding of flow (Baker et al. 2011), so figures match the flow literature.

Hue encodes direction, saturation encodes magnitude relative to ``max_flow`` (or the largest
known magnitude in the field); zero flow is white and unknown flow (NaN/inf, or Middlebury's
>= 1e9 marker) is black. Magnitudes beyond ``max_flow`` keep their hue, dimmed to 75%, as in
the reference ``flowToColor`` code.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from miburi.flow.io import UNKNOWN_FLOW, write_image

# colour-wheel segment lengths from the Middlebury code: chosen so perceptually similar hues
# get similar arc lengths
_SEGMENTS = (("RY", 15), ("YG", 6), ("GC", 4), ("CB", 11), ("BM", 13), ("MR", 6))


def make_colorwheel() -> np.ndarray:
    """The standard 55-colour wheel, float (55,3) RGB in [0,255], starting at red."""
    ramps = {  # (channel rising or falling, channel held at 255) for each segment
        "RY": (1, +1, 0), "YG": (0, -1, 1), "GC": (2, +1, 1),
        "CB": (1, -1, 2), "BM": (0, +1, 2), "MR": (2, -1, 0),
    }
    rows = []
    for name, n in _SEGMENTS:
        ch, sign, full = ramps[name]
        seg = np.zeros((n, 3))
        seg[:, full] = 255
        ramp = np.floor(255 * np.arange(n) / n)
        seg[:, ch] = ramp if sign > 0 else 255 - ramp
        rows.append(seg)
    return np.concatenate(rows)


_WHEEL = make_colorwheel()


def _known(flow) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(u, v, known) in float64 with unknown pixels zeroed, so they cannot set the scale."""
    f = np.asarray(flow, dtype=np.float64)
    if f.ndim != 3 or f.shape[2] != 2:
        raise ValueError(f"flow must be (H,W,2), got shape {f.shape}")
    known = (np.isfinite(f) & (np.abs(f) < UNKNOWN_FLOW)).all(axis=2)
    return np.where(known, f[..., 0], 0.0), np.where(known, f[..., 1], 0.0), known


def flow_to_color(flow, *, max_flow: float | None = None) -> np.ndarray:
    """Colour-code (H,W,2) flow -> uint8 RGB (H,W,3)."""
    if max_flow is not None and not (np.isfinite(max_flow) and max_flow > 0):
        raise ValueError(f"max_flow must be a positive number, got {max_flow}")
    u, v, known = _known(flow)
    rad = np.hypot(u, v)
    if max_flow is None:
        max_flow = float(rad.max(initial=0.0))
    scale = 1.0 / max(max_flow, np.finfo(np.float32).eps)
    u, v, rad = u * scale, v * scale, rad * scale

    n = len(_WHEEL)
    a = np.arctan2(-v, -u) / np.pi  # in [-1, 1]
    fk = (a + 1) / 2 * (n - 1)
    k0 = np.floor(fk).astype(int)
    k1 = (k0 + 1) % n
    w = (fk - k0)[..., None]
    col = ((1 - w) * _WHEEL[k0] + w * _WHEEL[k1]) / 255.0
    inside = (rad <= 1)[..., None]
    col = np.where(inside, 1 - rad[..., None] * (1 - col), col * 0.75)
    col[~known] = 0.0
    return np.clip(np.floor(255 * col), 0, 255).astype(np.uint8)


def save_flow_png(path, flow, *, max_flow: float | None = None) -> None:
    """Write the colour coding of `flow` as an image (format from the extension)."""
    write_image(path, flow_to_color(flow, max_flow=max_flow))


def flow_grid(images: Sequence[np.ndarray], flows: Sequence[np.ndarray], *,
              max_flow: float | None = None, shared_scale: bool = True) -> np.ndarray:
    """One row per (image, flow) pair: image | coloured flow; uint8 RGB.

    ``shared_scale`` normalises every row by the same maximum so rows are comparable (e.g. a
    network against ground truth); all images and flows must share one size.
    """
    if len(images) != len(flows) or not images:
        raise ValueError(f"need equally many images and flows, got {len(images)} and {len(flows)}")
    if max_flow is None and shared_scale:
        max_flow = max(float(np.hypot(*_known(f)[:2]).max(initial=0.0)) for f in flows) or None
    rows = []
    for img, fl in zip(images, flows):
        im = np.asarray(img)
        if im.ndim == 2:
            im = np.repeat(im[..., None], 3, axis=2)
        col = flow_to_color(fl, max_flow=max_flow)
        if im.shape != col.shape or im.dtype != np.uint8:
            raise ValueError(f"image {im.shape} {im.dtype} does not match flow colour {col.shape} uint8")
        rows.append(np.concatenate([im, col], axis=1))
    return np.concatenate(rows, axis=0)
