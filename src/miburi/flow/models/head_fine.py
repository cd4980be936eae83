"""Fine stages after FlowNetS's 1/4 prediction: 1/2 and 1/1 of the input, each a correction.

Why: FlowNetS stops at 1/4 and upsamples bilinearly, so every edge of its field is 4 px wide. On
its own that costs little (docs/records/gesture_flow/floor.json), but a network that refines a
sharp classical prior adds that blurred residual to it, and a correction of DIS's noise on a
wall bleeds into the thin limb beside it (docs/results.md, Session 25). Each fine stage sees
where the edges are (conv1's features at 1/2; at 1/1 the network's input itself: the images and,
with a prior, its flow and brightness error) and predicts a correction to the coarser flow
upsampled bilinearly. The correction starts at zero, so weights trained without these stages
load and compute what they did (up to two bilinear x2 steps in place of one x4).
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from .init import CORRECTION, tag
from .layers import deconv, match_size, predict_flow

FINE_CHANNELS = (64, 32)  # deconv outputs at 1/2 and 1/1 at width 1 (the att/mid heads' own)
FINE_SKIPS = ("conv1", None)  # what each stage joins: conv1's features at 1/2; None: the network's input at 1/1


class FineStage(nn.Module):
    """One step up: deconv the coarser features, join the skip and the upsampled flow, correct it."""

    def __init__(self, cin: int, skip: int, cout: int) -> None:
        super().__init__()
        self.deconv = deconv(cin, cout)
        self.channels = skip + cout + 2
        self.correct = tag(predict_flow(self.channels), CORRECTION)

    def forward(self, x: torch.Tensor, flow: torch.Tensor, skip: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        up = F.interpolate(flow, size=skip.shape[-2:], mode="bilinear", align_corners=False)
        x = torch.cat([skip, match_size(self.deconv(x), skip), up], dim=1)
        return x, up + self.correct(x)
