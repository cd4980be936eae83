"""FlowNet's correlation layer in pure PyTorch: no custom CUDA op to fail to build.

out[b, d, y, x] = mean_c f1[b, c, y, x] * f2[b, c, y + dy, x + dx] for every displacement
d = (dy, dx) on a grid of `stride` pixels within +-`max_displacement` (kernel size 1, as
FlowNetC). Looping over displacements keeps memory at one shifted copy instead of an unfold.
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F


class Correlation(nn.Module):
    def __init__(self, *, max_displacement: int = 20, stride: int = 2) -> None:
        super().__init__()
        if max_displacement < 0 or stride < 1:
            raise ValueError(f"need max_displacement >= 0 and stride >= 1, got {max_displacement}, {stride}")
        self.max_displacement, self.stride = max_displacement, stride
        self.offsets = list(range(-max_displacement, max_displacement + 1, stride))

    @property
    def out_channels(self) -> int:
        return len(self.offsets) ** 2

    def forward(self, f1: torch.Tensor, f2: torch.Tensor) -> torch.Tensor:
        if f1.shape != f2.shape:
            raise ValueError(f"feature shapes differ: {tuple(f1.shape)} vs {tuple(f2.shape)}")
        h, w = f1.shape[-2:]
        d = self.max_displacement
        f2p = F.pad(f2, (d, d, d, d))
        out = [
            (f1 * f2p[:, :, d + dy : d + dy + h, d + dx : d + dx + w]).mean(dim=1)
            for dy in self.offsets
            for dx in self.offsets
        ]
        return torch.stack(out, dim=1)
