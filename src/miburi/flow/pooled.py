"""Flow computed at one size, delivered coarser.

Why: a hand in a 320x240 frame is a few pixels wide; at 160x120 DIS's 8-px patches (and a
network's 1/4-resolution output) blur it into the arm. Computing flow at the camera's working
size and average-pooling the field keeps its accuracy while the recogniser downstream reads a
small input (measured in docs/notes/gesture_accuracy.md: DIS-fast at 320x240 pooled to 80x60
beats DIS-fast at 160x120 by 7 points of TSN accuracy). Pooled fields are in pixels of the
pooled grid (a 4 px motion at 320 is 1 px at 80).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def pool_flow(flow: torch.Tensor, factor: int) -> torch.Tensor:
    """(B,2,H,W) px -> (B,2,H//f,W//f) px of the coarser grid (mean over each f x f block)."""
    if factor == 1:
        return flow
    h, w = flow.shape[-2:]
    if h < factor or w < factor:
        raise ValueError(f"cannot pool a {w}x{h} flow field by {factor}")
    return F.avg_pool2d(flow, factor) / factor


class FlowWrapper(nn.Module):
    """A flow method around another (`self.method`) that still answers for it: model_name,
    width, card ... of the wrapped method show through."""

    def __getattr__(self, name: str):
        try:
            return super().__getattr__(name)
        except AttributeError:
            return getattr(super().__getattr__("method"), name)


class PooledFlow(FlowWrapper):
    """Any flow method (images in, dict with "flow" out) followed by `pool_flow`. Gradients pass
    through the pooling, so end-to-end training of a wrapped network still works."""

    def __init__(self, method: nn.Module, factor: int) -> None:
        super().__init__()
        if int(factor) < 1:
            raise ValueError(f"pool factor must be >= 1, got {factor}")
        self.method, self.factor = method, int(factor)

    def extra_repr(self) -> str:
        return f"factor={self.factor}"

    def forward(self, img1: torch.Tensor, img2: torch.Tensor) -> dict[str, torch.Tensor]:
        out = self.method(img1, img2)
        return {**out, "flow": pool_flow(out["flow"], self.factor)}


def unpooled(method: nn.Module) -> tuple[nn.Module, int]:
    """(the method under any PooledFlow wrappers, their total factor)."""
    factor = 1
    while isinstance(method, PooledFlow):
        factor *= method.factor
        method = method.method
    return method, factor
