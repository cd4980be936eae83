"""The camera's own motion, taken out of a flow field (TSN's "warped flow", iDT's compensation).

Why: a hand-held or head-mounted camera shakes by a fraction of a pixel per frame, as much as
most of a gesturing body moves, and every pixel carries it; the recogniser then has to find the
gesture under a global field it must learn to ignore, from few people. A robust affine fit to
the whole field (most of the frame is static scene) is the camera; the residual is what moved
in the world. TSN fits a homography to matched features; on a flow field the affine IRLS below
is the same idea at a fraction of the cost (a 160x120 field: well under a millisecond).
"""

from __future__ import annotations

import torch
from torch import nn

from .pooled import FlowWrapper

STRIDE = 4  # fit on every 4th pixel each way: 1/16 of the field decides 6 numbers
ITERS = 4  # reweightings (Cauchy weights on the residual, scale = 2 x its median)


def _basis(h: int, w: int, *, stride: int, device, dtype) -> tuple[torch.Tensor, torch.Tensor]:
    """(full-grid basis (H*W,3), fit-grid index): [1, x, y] in [-1, 1] coordinates."""
    ys = torch.linspace(-1.0, 1.0, h, device=device, dtype=dtype)
    xs = torch.linspace(-1.0, 1.0, w, device=device, dtype=dtype)
    gy, gx = torch.meshgrid(ys, xs, indexing="ij")
    basis = torch.stack([torch.ones_like(gx), gx, gy], dim=-1).reshape(-1, 3)
    sub = torch.arange(h * w, device=device).reshape(h, w)[::stride, ::stride].reshape(-1)
    return basis, sub


def camera_motion(flow: torch.Tensor, *, stride: int = STRIDE, iters: int = ITERS) -> torch.Tensor:
    """(B,2,H,W) px -> (B,2,H,W) px: the affine field that best explains most of each flow."""
    if flow.ndim != 4 or flow.shape[1] != 2:
        raise ValueError(f"flow must be (B,2,H,W), got {tuple(flow.shape)}")
    b, _, h, w = flow.shape
    f = flow.detach().float()
    basis, sub = _basis(h, w, stride=stride, device=f.device, dtype=f.dtype)
    a = basis[sub]  # (N,3)
    y = f.reshape(b, 2, -1)[:, :, sub].transpose(1, 2)  # (B,N,2)
    weight = torch.ones(b, a.shape[0], device=f.device, dtype=f.dtype)
    eye = 1e-6 * torch.eye(3, device=f.device, dtype=f.dtype)
    for it in range(iters + 1):
        aw = a[None] * weight[..., None]  # (B,N,3)
        coef = torch.linalg.solve(aw.transpose(1, 2) @ a[None] + eye, aw.transpose(1, 2) @ y)  # (B,3,2)
        if it == iters:
            break
        r = (y - a[None] @ coef).norm(dim=-1)  # (B,N)
        scale = 2.0 * r.median(dim=1, keepdim=True).values + 1e-3
        weight = 1.0 / (1.0 + (r / scale) ** 2)
    return (basis @ coef).transpose(1, 2).reshape(b, 2, h, w).to(flow.dtype)


def stabilize(flow: torch.Tensor, **kw) -> torch.Tensor:
    """The flow minus the camera's motion (`camera_motion`); gradients pass to the flow."""
    return flow - camera_motion(flow, **kw)


class StabilizedFlow(FlowWrapper):
    """Any flow method followed by `stabilize`: what the recogniser reads is motion in the scene."""

    def __init__(self, method: nn.Module) -> None:
        super().__init__()
        self.method = method

    def forward(self, img1: torch.Tensor, img2: torch.Tensor) -> dict[str, torch.Tensor]:
        out = self.method(img1, img2)
        return {**out, "flow": stabilize(out["flow"])}
