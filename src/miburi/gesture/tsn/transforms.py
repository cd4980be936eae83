"""TSN's input pipeline for flow, on torch tensors so on-the-fly (and end-to-end) flow passes
through the same differentiable crops as cached flow.

A video's snippets are one tensor (N, 2L, H, W) in *pixels*, x at even channels. Every snippet
of a video gets the same crop and flip (TSN's group transforms), or motion across segments
would not line up. As in TSN, crops are resized like images: flow values are not rescaled, so
a model expects the flow resolution it was trained at (its card records it). `normalize` maps
pixels to the scale TSN's network sees for cached JPEG flow: grey level minus 128, i.e.
``clip(f, ±20) * 255/40`` (centred at exactly 127.5, the zero of the quantisation).

Two departures from TSN's recipe, both because a gesturing person is not a UCF101 action
(docs/notes/gesture_accuracy.md has the measurements):

* **Camera motion is removed** (`compensate_camera`): each field loses its robust affine fit,
  as two-stream networks subtract the mean flow and iDT cancels the camera's homography. A
  robot's head shakes and pans; that motion covers the whole picture, while the gesturing arm
  is ~1 % of it, so uncompensated it dominates the globally pooled features.
* **Crops keep the person**: TSN's corner crops at 0.66 of the short side assume the action
  fills the frame; a standing user is a column ~25 % of the width, so they cut the gesture out
  of ~40 % of training samples. Scales are 1 and 0.875 at the inner 3x3 of TSN's 5x5 grid.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from miburi.errors import DataError
from miburi.gesture.flowcache import BOUND

SCALES = (1.0, 0.875)  # TSN's are (1, .875, .75, .66): its smaller crops cut the person's hands or head off
TSN_SCALES = (1.0, 0.875, 0.75, 0.66)
POSITIONS = ("inner", "tsn")  # inner: the 3x3 middle of TSN's 5x5 grid of crop offsets; tsn: its 13
TSN_SCALE = 256 / 224  # TSN resizes to 256 before cropping 224


def scale_size(size: int) -> int:
    """The short side a frame is resized to before taking `size` crops (256 for 224)."""
    return int(round(size * TSN_SCALE))


def normalize(flow: torch.Tensor, *, rgb: bool = False) -> torch.Tensor:
    """Flow px -> ±127.5 as TSN's JPEG flow; RGB 0..255 -> the same range, centred."""
    return flow - 127.5 if rgb else flow.clamp(-BOUND, BOUND) * (255.0 / (2 * BOUND))


def _affine_basis(h: int, w: int, device) -> torch.Tensor:
    ys = torch.linspace(-1.0, 1.0, h, device=device)
    xs = torch.linspace(-1.0, 1.0, w, device=device)
    gy, gx = torch.meshgrid(ys, xs, indexing="ij")
    return torch.stack([torch.ones_like(gx), gx, gy])  # (3, H, W)


def compensate_camera(x: torch.Tensor, *, iters: int = 3, samples: int = 600) -> torch.Tensor:
    """(..., 2L, H, W) px -> the same with each field's camera motion (a robust affine fit of
    u and v over the picture) subtracted. The fit uses ~`samples` grid pixels and re-fits on
    the inliers (residual < 3 robust sigmas) `iters` times, so a moving person — a minority of
    the pixels — is not part of the camera. NaN marks flow that was not computed (the columns
    outside `crop_columns`): the fit reads only the rest, and NaN stays NaN. The fit is not
    differentiated (end-to-end gradients pass through the subtraction)."""
    c, h, w = x.shape[-3:]
    if c % 2:
        raise ValueError(f"flow stacks have x/y channel pairs, got {c} channels")
    step = max(1, int(round((h * w / samples) ** 0.5)))
    with torch.no_grad(), torch.autocast(device_type=x.device.type, enabled=False):
        basis = _affine_basis(h, w, x.device)
        a = basis[:, ::step, ::step].reshape(3, -1).T  # (P, 3)
        f = x.detach().float().reshape(-1, 2, h, w)[..., ::step, ::step].reshape(-1, 2, a.shape[0]).transpose(1, 2)
        known = torch.isfinite(f).all(dim=-1)  # (N, P)
        f = torch.where(known[..., None], f, 0.0)
        weight = known.float()
        eye = 1e-6 * torch.eye(3, device=x.device)
        for _ in range(max(1, iters)):
            atw = a.T[None] * weight[:, None, :]  # (N, 3, P)
            coef = torch.linalg.solve(atw @ a + eye, atw @ f)  # (N, 3, 2)
            d = f - a @ coef  # (N, P, 2); the norm written out: .norm(dim=-1) over 2 is ~30x slower on CPU
            res = torch.where(known, torch.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]), float("nan"))
            sigma = 1.4826 * res.nanmedian(dim=1, keepdim=True).values + 0.01  # the median of the known ones
            weight = (res < 3.0 * sigma).float()  # NaN compares false: unknown pixels stay out
        cam = torch.einsum("kp,nkc->ncp", basis.reshape(3, -1), coef).reshape(*x.shape)
    return x - cam.to(x.dtype)


def flip(x: torch.Tensor, *, rgb: bool = False) -> torch.Tensor:
    """Mirror horizontally; a mirrored motion runs the other way, so x-flow changes sign (a
    mirrored frame is just mirrored)."""
    out = torch.flip(x, dims=[-1])
    if rgb:
        return out
    sign = torch.ones(x.shape[-3], dtype=x.dtype, device=x.device)
    sign[0::2] = -1
    return out * sign[:, None, None]


def resize(x: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """Bilinear, antialiased when shrinking (flow computed at 320x240 halves without aliasing)."""
    if tuple(x.shape[-2:]) == (height, width):
        return x
    lead = x.shape[:-3]
    shrink = height < x.shape[-2] or width < x.shape[-1]
    y = F.interpolate(x.reshape(-1, *x.shape[-3:]), size=(height, width), mode="bilinear", align_corners=False,
                      antialias=shrink)
    return y.reshape(*lead, *y.shape[-3:])


def rescale(x: torch.Tensor, short: int) -> torch.Tensor:
    """Resize so the shorter side is `short`, keeping the aspect ratio."""
    h, w = x.shape[-2:]
    if min(h, w) == short:
        return x
    k = short / min(h, w)
    return resize(x, max(short, int(round(h * k))), max(short, int(round(w * k))))


def _fixed_offsets(w: int, h: int, cw: int, ch: int, *, more: bool) -> list[tuple[int, int]]:
    """TSN's fixed crop positions: corners and centre (+ 8 more with `more`)."""
    ws, hs = (w - cw) // 4, (h - ch) // 4
    out = [(0, 0), (4 * ws, 0), (0, 4 * hs), (4 * ws, 4 * hs), (2 * ws, 2 * hs)]
    if more:
        out += [(0, 2 * hs), (4 * ws, 2 * hs), (2 * ws, 4 * hs), (2 * ws, 0),
                (ws, hs), (3 * ws, hs), (ws, 3 * hs), (3 * ws, 3 * hs)]
    return out


def multiscale_crop(x: torch.Tensor, size: int, rng: np.random.Generator, *, scales=SCALES,
                    max_distort: int = 1, positions: str = "inner") -> torch.Tensor:
    """TSN's GroupMultiScaleCrop: crop sides drawn from scales x the short side (aspect
    distortion up to `max_distort` scale steps), at a fixed position ("tsn": TSN's 13, corners
    included; "inner": the 9 inner points of its 5x5 quarter grid), resized to size."""
    if positions not in POSITIONS:
        raise ValueError(f"positions must be one of {POSITIONS}, got {positions!r}")
    h, w = x.shape[-2:]
    base = min(h, w)
    sides = [size if abs(int(base * s) - size) < 3 else int(base * s) for s in scales]
    pairs = [(cw, ch) for i, ch in enumerate(sides) for j, cw in enumerate(sides) if abs(i - j) <= max_distort]
    cw, ch = pairs[rng.integers(len(pairs))]
    cw, ch = min(cw, w), min(ch, h)
    if positions == "tsn":
        offsets = _fixed_offsets(w, h, cw, ch, more=True)
    else:
        ws, hs = (w - cw) // 4, (h - ch) // 4
        offsets = [(i * ws, j * hs) for i in (1, 2, 3) for j in (1, 2, 3)]
    ox, oy = offsets[rng.integers(len(offsets))]
    return resize(x[..., oy:oy + ch, ox:ox + cw], size, size)


def train_transform(x: torch.Tensor, size: int, rng: np.random.Generator, *,
                    scales=SCALES, positions: str = "inner", rgb: bool = False) -> tuple[torch.Tensor, bool]:
    """(N, 2L, H, W) px -> ((N, 2L, size, size) network input, mirrored?): camera motion
    removed, rescale, multi-scale crop, flip with p=0.5. The caller must know about the flip:
    mirroring turns some gestures into others (on-the-left <-> on-the-right), see `mirror_labels`.
    `rgb`: (N, 3, H, W) frames, kept as they are (no camera motion to remove)."""
    x = x if rgb else compensate_camera(x)
    x = multiscale_crop(rescale(x, scale_size(size)), size, rng, scales=scales, positions=positions)
    flipped = bool(rng.random() < 0.5)
    return normalize(flip(x, rgb=rgb) if flipped else x, rgb=rgb), flipped


MIRROR_PAIRS = (("on-the-left", "on-the-right"),)


def mirror_labels(classes) -> list[int]:
    """Label of each class after a horizontal flip: a mirrored person pointing to their left
    points to their right, so TSN's flip augmentation must swap those labels (other gestures
    are their own mirror image)."""
    classes = list(classes)
    out = list(range(len(classes)))
    for a, b in MIRROR_PAIRS:
        if a in classes and b in classes:
            ia, ib = classes.index(a), classes.index(b)
            out[ia], out[ib] = ib, ia
    return out


def crop_columns(width: int, height: int, size: int, *, margin: int = 0) -> tuple[int, int]:
    """The columns [c0, c1) of a (height, width) field that `center_crop` reads (its bilinear
    rescale's taps included), widened by `margin` on each side: flow outside them is never
    seen by the test crop, so a recognizer need not compute it."""
    short = scale_size(size)
    ws = max(short, int(round(width * short / min(height, width))))
    ox = (ws - size) // 2
    if ws == width:
        c0, c1 = ox, ox + size
    else:
        ratio = width / ws  # align_corners=False: output pixel j is centred on input (j + 0.5) * ratio - 0.5
        reach = max(1.0, ratio)  # bilinear's taps, widened by the antialiasing of a shrink
        c0 = int(np.floor((ox + 0.5) * ratio - 0.5 - reach))
        c1 = int(np.floor((ox + size - 0.5) * ratio - 0.5 + reach)) + 2
    return max(0, c0 - margin), min(width, c1 + margin)


def center_crop(x: torch.Tensor, size: int, *, rgb: bool = False) -> torch.Tensor:
    """(N, 2L, H, W) px -> (N, 2L, size, size): TSN's test input (scale to 256, centre 224),
    camera motion removed as in training. Flow outside `crop_columns` may be NaN (not computed)."""
    x = rescale(x if rgb else compensate_camera(x), scale_size(size))
    h, w = x.shape[-2:]
    oy, ox = (h - size) // 2, (w - size) // 2
    out = x[..., oy:oy + size, ox:ox + size]
    if not (torch.isfinite(out[..., 0]).all() and torch.isfinite(out[..., -1]).all()):
        raise DataError(f"the {size}x{size} test crop reads flow that is NaN (not computed, or a broken flow method)")
    return normalize(out, rgb=rgb)


def ten_crop(x: torch.Tensor, size: int, *, rgb: bool = False) -> torch.Tensor:
    """(N, 2L, H, W) px -> (10, N, 2L, size, size): 4 corners + centre, and their mirrors."""
    x = rescale(x if rgb else compensate_camera(x), scale_size(size))
    h, w = x.shape[-2:]
    crops = [x[..., oy:oy + size, ox:ox + size] for ox, oy in _fixed_offsets(w, h, size, size, more=False)]
    crops += [flip(c, rgb=rgb) for c in crops]
    return normalize(torch.stack(crops), rgb=rgb)


def test_transform(x: torch.Tensor, size: int, *, crops: int = 1, rgb: bool = False) -> torch.Tensor:
    """(crops, N, 2L, size, size) for 1 (centre) or 10 crops."""
    if crops == 1:
        return center_crop(x, size, rgb=rgb)[None]
    if crops == 10:
        return ten_crop(x, size, rgb=rgb)
    raise ValueError(f"crops must be 1 or 10, got {crops}")
