"""The paper's attention (eq. 1): y = sigmoid(x + x * A(x)), A from Table I."""

from __future__ import annotations

import torch
import torch.nn as nn

from .init import GATE, tag
from .layers import match_size


class Attention(nn.Module):
    """A(x): two 3x3/2 convs down to C/8 and two 4x4/2 deconvs back to C (Table I).

    Table I's "attdeconv2 input attdeconv2" is read as attdeconv1. On odd feature sizes the
    round trip through /4 does not land on x's size, so A(x) is resized to x (any input works).
    """

    def __init__(self, channels: int) -> None:
        super().__init__()
        c4, c8 = max(1, channels // 4), max(1, channels // 8)
        act = lambda: nn.LeakyReLU(0.1, inplace=True)  # noqa: E731
        self.attend = nn.Sequential(
            nn.Conv2d(channels, c4, 3, 2, 1), act(),
            nn.Conv2d(c4, c8, 3, 2, 1), act(),
            nn.ConvTranspose2d(c8, c4, 4, 2, 1), act(),
            tag(nn.ConvTranspose2d(c4, channels, 4, 2, 1), GATE),
        )  # fmt: skip

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(x + x * match_size(self.attend(x), x))
