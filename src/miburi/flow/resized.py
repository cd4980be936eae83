"""Flow computed at a smaller size, delivered at the input's.

Why: a slow method is often run on downscaled frames (TV-L1 at 160x120 costs a quarter of
320x240), and its consumers (a TSN, an EPE against full-size ground truth) then read that coarse
field. Wrapping the method keeps the one contract (images in, dict with "flow" out at input
resolution), so `flow eval --size` measures exactly the field such a pipeline sees.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from .pooled import FlowWrapper


class AtSize(FlowWrapper):
    """`method` on the images resized to `size` (W, H); its flow resized back, values rescaled."""

    def __init__(self, method: nn.Module, size: tuple[int, int]) -> None:
        super().__init__()
        w, h = (int(v) for v in size)
        if w < 1 or h < 1:
            raise ValueError(f"size must be positive, got {size}")
        self.method, self.size = method, (w, h)

    def extra_repr(self) -> str:
        return f"size={self.size[0]}x{self.size[1]}"

    def forward(self, img1: torch.Tensor, img2: torch.Tensor) -> dict[str, torch.Tensor]:
        if img1.dim() != 4 or img1.shape != img2.shape:
            raise ValueError(f"expected two (B,3,H,W) images of one shape, got {tuple(img1.shape)} and {tuple(img2.shape)}")
        (h, w), (sw, sh) = img1.shape[-2:], self.size
        if (sw, sh) == (w, h):
            return self.method(img1, img2)
        small = [F.interpolate(x, size=(sh, sw), mode="bilinear", align_corners=False, antialias=True) for x in (img1, img2)]
        out = self.method(*small)
        flow = F.interpolate(out["flow"], size=(h, w), mode="bilinear", align_corners=False)
        scale = torch.tensor([w / sw, h / sh], dtype=flow.dtype, device=flow.device).view(1, 2, 1, 1)
        return {**out, "flow": flow * scale}
