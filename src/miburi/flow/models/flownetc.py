"""FlowNetC (Dosovitskiy et al. 2015), Table III's correlation baseline.

Siamese conv1-conv3 on each frame, correlation at 1/8 (max displacement 20, stride 2 -> 441
channels) plus a 1x1 "redirect" of frame 1's features, then FlowNetS's conv3_1 ... conv6_1 and
its refinement decoder.
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from .correlation import Correlation
from .flownet import DIV_FLOW
from .head_base import BaseHead
from .init import init_weights
from .layers import Padder, check_pair, conv, scaled
from .registry import ModelInfo, register_model


class FlowNetC(nn.Module):
    def __init__(self, *, width: float = 1.0, max_displacement: int = 20, stride: int = 2, init: str = "flownet") -> None:
        super().__init__()
        c = lambda n: scaled(n, width)  # noqa: E731
        self.conv1 = conv(3, c(64), kernel=7, stride=2)
        self.conv2 = conv(c(64), c(128), kernel=5, stride=2)
        self.conv3 = conv(c(128), c(256), kernel=5, stride=2)
        self.corr = Correlation(max_displacement=max_displacement, stride=stride)
        self.corr_act = nn.LeakyReLU(0.1, inplace=True)
        self.redir = conv(c(256), c(32), kernel=1)
        self.conv3_1 = conv(self.corr.out_channels + c(32), c(256))
        self.conv4 = conv(c(256), c(512), stride=2)
        self.conv4_1 = conv(c(512), c(512))
        self.conv5 = conv(c(512), c(512), stride=2)
        self.conv5_1 = conv(c(512), c(512))
        self.conv6 = conv(c(512), c(1024), stride=2)
        self.conv6_1 = conv(c(1024), c(1024))
        channels = {"conv2": c(128), "conv3_1": c(256), "conv4_1": c(512), "conv5_1": c(512), "conv6_1": c(1024)}
        self.head = BaseHead(channels, width=width, attention=False, full_res=False)
        init_weights(self, init)

    def forward(self, img1: torch.Tensor, img2: torch.Tensor) -> dict:
        check_pair(img1, img2)
        padder = Padder(img1.shape, multiple=64)
        a, b = padder(img1 - 0.5), padder(img2 - 0.5)
        a2 = self.conv2(self.conv1(a))
        a3, b3 = self.conv3(a2), self.conv3(self.conv2(self.conv1(b)))
        x = torch.cat([self.corr_act(self.corr(a3, b3)), self.redir(a3)], dim=1)
        f = {"conv2": a2, "conv3_1": self.conv3_1(x)}
        f["conv4_1"] = self.conv4_1(self.conv4(f["conv3_1"]))
        f["conv5_1"] = self.conv5_1(self.conv5(f["conv4_1"]))
        f["conv6_1"] = self.conv6_1(self.conv6(f["conv5_1"]))
        flows = [fl * DIV_FLOW for fl in self.head(f, a)]
        full = F.interpolate(flows[0], size=a.shape[-2:], mode="bilinear", align_corners=False)
        return {"flow": padder.unpad(full), "flows": flows, "padding": padder.pad}


register_model(ModelInfo("flownetc", FlowNetC, "FlowNetC", 39e6, 0.150, 2.19, tags=("related",)))
