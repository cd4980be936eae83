"""SpyNet (Ranjan & Black 2017), Table III's pyramid baseline.

A 5-level image pyramid; at each level, from coarse to fine, a small CNN G_k sees frame 1,
frame 2 warped by the upsampled flow so far, and that flow, and predicts a residual. Each G_k is
five 7x7 convs (8-32-64-32-16-2), 1.2M parameters in all.
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from miburi.flow.warp import backward_warp

from .init import PREDICT, init_weights, tag
from .layers import Padder, check_pair, scaled
from .registry import ModelInfo, register_model

_MEAN = (0.485, 0.456, 0.406)
_STD = (0.229, 0.224, 0.225)


def _level(width: float) -> nn.Sequential:
    chans = [8] + [scaled(c, width) for c in (32, 64, 32, 16)] + [2]
    layers: list[nn.Module] = []
    for i, (cin, cout) in enumerate(zip(chans[:-1], chans[1:])):
        last = i == len(chans) - 2
        layers.append(tag(nn.Conv2d(cin, cout, 7, 1, 3), PREDICT) if last else nn.Conv2d(cin, cout, 7, 1, 3))
        if not last:
            layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


class SpyNet(nn.Module):
    def __init__(self, *, width: float = 1.0, levels: int = 5, init: str = "flownet") -> None:
        super().__init__()
        self.levels = levels
        self.G = nn.ModuleList(_level(width) for _ in range(levels))
        init_weights(self, init)
        self.register_buffer("mean", torch.tensor(_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(_STD).view(1, 3, 1, 1), persistent=False)

    def forward(self, img1: torch.Tensor, img2: torch.Tensor) -> dict:
        check_pair(img1, img2)
        padder = Padder(img1.shape, multiple=2 ** (self.levels - 1))
        a, b = padder((img1 - self.mean) / self.std), padder((img2 - self.mean) / self.std)
        pyramid = [(a, b)]
        for _ in range(self.levels - 1):
            a, b = F.avg_pool2d(a, 2), F.avg_pool2d(b, 2)
            pyramid.append((a, b))
        flow = torch.zeros_like(pyramid[-1][0][:, :2])
        flows = []
        for k in range(self.levels - 1, -1, -1):  # coarse to fine; flow in level-k pixels
            a, b = pyramid[k]
            if flow.shape[-2:] != a.shape[-2:]:
                flow = 2.0 * F.interpolate(flow, size=a.shape[-2:], mode="bilinear", align_corners=False)
            warped, _ = backward_warp(b, flow, exact=False)  # grid_sample: fast, ~1e-4 px
            flow = flow + self.G[k](torch.cat([a, warped, flow], dim=1))
            flows.append(flow * 2**k)  # in full-resolution pixels, like the FlowNets
        return {"flow": padder.unpad(flow), "flows": flows[::-1], "padding": padder.pad}


register_model(ModelInfo("spynet", SpyNet, "SpyNet", 1.2e6, 0.069, 2.63, tags=("related",)))
