"""Backward warping by a flow field: out(x) = img(x + flow(x)), bilinear, zeros outside.

SpyNet-style residual refinement, photometric checks and the data generators' self-tests rely
on this, so it must be exact. ``F.grid_sample`` is not: it takes float32 coordinates normalised
to [-1, 1], which cannot represent pixel positions exactly, and an integer shift at 1024 px width
comes back with errors near 1e-4 (also with a float64-built grid). So the bilinear sample is done
in pixel coordinates with ``gather``: an integer shift reproduces pixels bit-exactly and a
size-1 dimension needs no special case. ``exact=False`` keeps the faster ``grid_sample`` path
for callers that prefer speed (live CPU inference). Semantics match ``grid_sample(align_corners=True,
padding_mode="zeros")`` with the pixel mapping i <-> -1 + 2 i / (size - 1) (tested against it).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F


def _check(img: torch.Tensor, flow: torch.Tensor) -> None:
    if img.ndim != 4 or flow.ndim != 4 or flow.shape[1] != 2 \
            or flow.shape[0] != img.shape[0] or flow.shape[2:] != img.shape[2:]:
        raise ValueError(f"need img (B,C,H,W) and flow (B,2,H,W) of the same B,H,W; "
                         f"got {tuple(img.shape)} and {tuple(flow.shape)}")
    if not img.is_floating_point():
        raise ValueError(f"img must be a floating-point tensor, got {img.dtype}")


def backward_warp(img: torch.Tensor, flow: torch.Tensor, *,
                  exact: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
    """Sample `img` (B,C,H,W) at x + flow(x), `flow` (B,2,H,W) in pixels (u=x, v=y).

    Returns ``(warped, valid)``: warped (B,C,H,W) in img's dtype, and valid (B,1,H,W) bool,
    True where the sample point lies inside the image (0 <= x+u <= W-1, 0 <= y+v <= H-1).
    Samples straddling the border blend with zeros; use `valid` to ignore them. NaN/inf flow
    samples nothing (zero, invalid). Differentiable with respect to both img and flow.
    ``exact=False`` uses ``grid_sample`` instead: ~8x faster on CPU, errors up to ~1e-4.
    """
    _check(img, flow)
    b, c, h, w = img.shape
    dt = torch.promote_types(flow.dtype, torch.float32)  # half-precision pixel indices are inexact
    ys = torch.arange(h, device=flow.device, dtype=dt).view(1, h, 1)
    xs = torch.arange(w, device=flow.device, dtype=dt).view(1, 1, w)
    px = xs + flow[:, 0].to(dt)
    py = ys + flow[:, 1].to(dt)
    valid = ((px >= 0) & (px <= w - 1) & (py >= 0) & (py <= h - 1)).unsqueeze(1)
    # points beyond one pixel outside sample nothing anyway; clamping keeps the index cast safe
    px = torch.nan_to_num(px, nan=-2.0).clamp(-2.0, w + 1.0)
    py = torch.nan_to_num(py, nan=-2.0).clamp(-2.0, h + 1.0)
    if not exact:
        grid = torch.stack([px * (2 / max(w - 1, 1)) - 1, py * (2 / max(h - 1, 1)) - 1], -1)
        out = F.grid_sample(img, grid.to(img.dtype), mode="bilinear", padding_mode="zeros",
                            align_corners=True)
        # a size-1 axis maps every coordinate to pixel 0 in grid_sample; mask what lies outside
        return (out * valid.to(out.dtype) if h == 1 or w == 1 else out), valid
    x0, y0 = torch.floor(px), torch.floor(py)
    fx, fy = px - x0, py - y0
    flat = img.reshape(b, c, h * w)

    def corner(xi: torch.Tensor, yi: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
        inside = (xi >= 0) & (xi <= w - 1) & (yi >= 0) & (yi <= h - 1)
        idx = (yi.clamp(0, h - 1) * w + xi.clamp(0, w - 1)).long().view(b, 1, h * w)
        vals = flat.gather(2, idx.expand(b, c, h * w)).view(b, c, h, w)
        return vals * (weight * inside).unsqueeze(1)

    out = (corner(x0, y0, (1 - fx) * (1 - fy)) + corner(x0 + 1, y0, fx * (1 - fy))
           + corner(x0, y0 + 1, (1 - fx) * fy) + corner(x0 + 1, y0 + 1, fx * fy))
    return out.to(img.dtype), valid


def warp_numpy(img: np.ndarray, flow: np.ndarray, *, exact: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """numpy convenience: img (H,W) or (H,W,C), flow (H,W,2) -> (float32 warped like img, bool (H,W))."""
    im = np.asarray(img)
    fl = np.asarray(flow)
    grey = im.ndim == 2
    if grey:
        im = im[..., None]
    if im.ndim != 3 or fl.shape != im.shape[:2] + (2,):
        raise ValueError(f"need img (H,W[,C]) and flow (H,W,2) of the same H,W; "
                         f"got {np.shape(img)} and {fl.shape}")
    t_img = torch.from_numpy(np.ascontiguousarray(im, dtype=np.float32)).permute(2, 0, 1)[None]
    t_flow = torch.from_numpy(np.ascontiguousarray(fl, dtype=np.float32)).permute(2, 0, 1)[None]
    with torch.no_grad():
        warped, valid = backward_warp(t_img, t_flow, exact=exact)
    out = warped[0].permute(1, 2, 0).numpy()
    return (out[..., 0] if grey else out), valid[0, 0].numpy()
