"""Backward warping by a flow field: out(x) = img(x + flow(x)), bilinear, zeros outside.

SpyNet-style residual refinement, photometric checks and the data generators' self-tests all
rely on this, so the pixel -> normalised mapping has to match ``grid_sample``'s
``align_corners=True`` convention exactly (pixel centre i <-> -1 + 2 i / (size - 1)); an
off-by-half-pixel mapping here silently biases every flow estimate built on top of it.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F


def _normalise(coord: torch.Tensor, size: int) -> torch.Tensor:
    # size 1: grid_sample maps every coordinate to pixel 0, so out-of-range samples are masked
    # by `valid` in backward_warp instead
    return coord * (2.0 / max(size - 1, 1)) - 1.0


def backward_warp(img: torch.Tensor, flow: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Sample `img` (B,C,H,W) at x + flow(x) with `flow` (B,2,H,W) in pixels (u=x, v=y).

    Returns ``(warped, valid)``: warped (B,C,H,W) in img's dtype, and valid (B,1,H,W) bool,
    True where the sample point lies inside the image (0 <= x+u <= W-1, 0 <= y+v <= H-1).
    Samples straddling the border blend with zeros (``padding_mode="zeros"``); use `valid` to
    ignore them. Differentiable with respect to both img and flow.
    """
    if img.ndim != 4 or flow.ndim != 4 or flow.shape[1] != 2 \
            or flow.shape[0] != img.shape[0] or flow.shape[2:] != img.shape[2:]:
        raise ValueError(f"need img (B,C,H,W) and flow (B,2,H,W) of the same B,H,W; "
                         f"got {tuple(img.shape)} and {tuple(flow.shape)}")
    if not img.is_floating_point():
        raise ValueError(f"img must be a floating-point tensor, got {img.dtype}")
    _, _, h, w = img.shape
    dt = torch.promote_types(flow.dtype, torch.float32)  # half-precision pixel indices are inexact
    ys = torch.arange(h, device=flow.device, dtype=dt).view(1, h, 1)
    xs = torch.arange(w, device=flow.device, dtype=dt).view(1, 1, w)
    px = xs + flow[:, 0].to(dt)
    py = ys + flow[:, 1].to(dt)
    grid = torch.stack([_normalise(px, w), _normalise(py, h)], dim=-1).to(img.dtype)
    warped = F.grid_sample(img, grid, mode="bilinear", padding_mode="zeros", align_corners=True)
    valid = ((px >= 0) & (px <= w - 1) & (py >= 0) & (py <= h - 1)).unsqueeze(1)
    if h == 1 or w == 1:
        warped = warped * valid.to(warped.dtype)
    return warped, valid


def warp_numpy(img: np.ndarray, flow: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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
        warped, valid = backward_warp(t_img, t_flow)
    out = warped[0].permute(1, 2, 0).numpy()
    return (out[..., 0] if grey else out), valid[0, 0].numpy()
