"""A narrow ResNet for flow stacks on a 2-core CPU, the deployable alternative to BN-Inception.

Why this shape: plain 3x3 convolutions run at full speed through oneDNN (and AMX in bf16) on a
CPU, where depthwise convolutions (MobileNet) are memory-bound and gain little; one residual
block per stage at widths 32-256 keeps 25 snippets at 112 px near 2 GMAC per video, ~25x less
than BN-Inception at 224 px. BN after every conv keeps TSN's partial-BN scheme meaningful.

Downsampling shortcuts average-pool before their 1x1 conv (ResNet-D), never a strided 1x1
conv: a gesture's flow is a few-pixel blob (a hand), and three stride-2 1x1 shortcuts keep
1 pixel in 64, so with the residual branches zero-initialised ~90 % of blob positions gave the
pooled features no response at all and training barely moved (docs/notes/gesture_accuracy.md).
"""

from __future__ import annotations

import torch
import torch.nn as nn

WIDTHS = (32, 64, 128, 256)


class BasicBlock(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.down = None
        if stride != 1 or cin != cout:
            pool = [nn.AvgPool2d(stride, stride=stride, ceil_mode=True, count_include_pad=False)] if stride != 1 else []
            self.down = nn.Sequential(*pool, nn.Conv2d(cin, cout, 1, bias=False), nn.BatchNorm2d(cout))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = torch.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return torch.relu(y + (x if self.down is None else self.down(x)))


class SmallFlowNet(nn.Module):
    """(N, in_channels, H, W) -> (N, widths[-1]); any H, W >= 16."""

    def __init__(self, in_channels: int = 10, widths: tuple[int, ...] = WIDTHS) -> None:
        super().__init__()
        self.in_channels = int(in_channels)
        self.out_features = int(widths[-1])
        self.conv1 = nn.Conv2d(self.in_channels, widths[0], 5, stride=2, padding=2, bias=False)
        self.bn1 = nn.BatchNorm2d(widths[0])
        self.pool = nn.MaxPool2d(3, stride=2, padding=1)
        layers, cin = [], widths[0]
        for i, w in enumerate(widths):
            layers.append(BasicBlock(cin, w, 1 if i == 0 else 2))
            cin = w
        self.layers = nn.Sequential(*layers)
        self.global_pool = nn.AdaptiveAvgPool2d(1)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
        for blk in self.layers:  # zero-init the last BN of each block: a block starts as identity
            nn.init.zeros_(blk.bn2.weight)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.pool(torch.relu(self.bn1(self.conv1(x))))
        return self.global_pool(self.layers(x)).flatten(1)

    @property
    def first_conv(self) -> nn.Conv2d:
        return self.conv1
