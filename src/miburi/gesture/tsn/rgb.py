"""TSN's RGB stream as one more input method: each frame pair's first frame as a 3-channel
"field" (0..255), so RGB snippets go through the same caches, sampling and recognizer as flow,
and the late fusion of the two streams (TSN's two-stream result) fuses two models' saved scores
(`gesture fuse-scores`; live spotting reads flow only). What differs is the input transform (transforms.py: no camera compensation, a
mirror changes no sign, values centred at 127.5) and one frame per snippet (length 1)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

RGB = "rgb"


class FrameField(nn.Module):
    """(img1, img2) (B,3,H,W) in [0,1] -> {"flow": img1 * 255}, average-pooled by `pool`."""

    model_name = RGB

    def __init__(self, pool: int = 1) -> None:
        super().__init__()
        self.pool = int(pool)

    def forward(self, img1: torch.Tensor, img2: torch.Tensor) -> dict[str, torch.Tensor]:
        x = img1.float() * 255.0
        if self.pool > 1:
            x = F.avg_pool2d(x, self.pool)
        return {"flow": x, "flows": [x]}


def field_channels(method: str | None) -> int:
    """Channels per field of an input method: 3 for RGB frames, 2 for any flow."""
    return 3 if method == RGB else 2


def load_input(method: str, *, weights: str | None = None, width: float | None = None, pool: int = 1) -> nn.Module:
    """`rgb` or any flow method (miburi.flow.methods.load_method)."""
    if method.lower() == RGB:
        from miburi.errors import MiburiError

        if weights or width:
            raise MiburiError("rgb reads the frames themselves: --weights and --width do not apply")
        if int(pool) < 1:
            raise MiburiError(f"pool factor must be >= 1, got {pool}")
        return FrameField(pool).eval()
    from miburi.flow.methods import load_method

    return load_method(method, weights=weights, width=width, pool=pool)
