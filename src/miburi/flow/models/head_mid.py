"""The paper's midway head (Table II): predict at 1/16 first from features of every scale,
then go down to 1/32, 1/64 and up to 1/8 ... 1/1 from there. `attention=True` is AttMid.

Readings of Table II (see docs/architecture.md): deconv4/deconv5 are strided convs going
*down* to meet block5_1/block6_1; deconv2 takes concat3 (514 ch); concat2 joins block2.
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from .attention import Attention
from .init import RESAMPLE, tag
from .layers import after_sigmoid, conv, deconv, match_size, predict_flow, scaled, upsample_flow


class _Predict(nn.Module):
    def __init__(self, channels: int, *, attention: bool) -> None:
        super().__init__()
        self.attend = Attention(channels) if attention else nn.Identity()
        self.predict = predict_flow(channels)

    def forward(self, x: torch.Tensor):
        x = self.attend(x)
        return x, self.predict(x)


class MidHead(nn.Module):
    def __init__(self, enc_channels: dict[str, int], *, width: float, attention: bool, full_res: bool = True) -> None:
        super().__init__()
        e = enc_channels
        c_mid = e["conv2"] + e["conv3_1"] + e["conv4_1"] + e["conv5_1"] + e["conv6_1"]  # 2432 at width 1
        self.pr4 = _Predict(c_mid, attention=attention)
        # down: 1/16 -> 1/32 -> 1/64
        self.down4 = tag(nn.Conv2d(2, 2, 4, 2, 1, bias=False), RESAMPLE)
        self.deconv4 = after_sigmoid(conv(c_mid, scaled(512, width), kernel=4, stride=2), attention)
        c5 = e["conv5_1"] + scaled(512, width) + 2
        self.pr5 = _Predict(c5, attention=attention)
        self.down5 = tag(nn.Conv2d(2, 2, 4, 2, 1, bias=False), RESAMPLE)
        self.deconv5 = after_sigmoid(conv(c5, scaled(1024, width), kernel=4, stride=2), attention)
        c6 = e["conv6_1"] + scaled(1024, width) + 2
        self.pr6 = _Predict(c6, attention=attention)
        # up: 1/16 -> 1/8 -> 1/4 -> 1/2 -> 1/1
        self.up4, self.deconv3 = upsample_flow(), after_sigmoid(deconv(c_mid, scaled(256, width)), attention)
        c3 = e["conv3_1"] + scaled(256, width) + 2
        self.pr3 = _Predict(c3, attention=attention)
        self.up3, self.deconv2 = upsample_flow(), after_sigmoid(deconv(c3, scaled(128, width)), attention)
        c2 = e["conv2"] + scaled(128, width) + 2
        self.pr2 = _Predict(c2, attention=attention)
        self.up2, self.deconv1 = upsample_flow(), after_sigmoid(deconv(c2, scaled(64, width)), attention)
        c1 = scaled(64, width) + 2
        self.pr1 = _Predict(c1, attention=attention)
        self.up1, self.deconv0 = upsample_flow(), after_sigmoid(deconv(c1, scaled(32, width)), attention)
        self.pr0 = _Predict(scaled(32, width) + 2, attention=attention)

    def forward(self, feats: dict[str, torch.Tensor], image: torch.Tensor) -> list[torch.Tensor]:
        ref = feats["conv4_1"]
        size = ref.shape[-2:]
        gathered = [
            F.adaptive_avg_pool2d(feats["conv2"], size),
            F.adaptive_avg_pool2d(feats["conv3_1"], size),
            ref,
            F.interpolate(feats["conv5_1"], size=size, mode="bilinear", align_corners=False),
            F.interpolate(feats["conv6_1"], size=size, mode="bilinear", align_corners=False),
        ]
        x4, flow4 = self.pr4(torch.cat(gathered, 1))

        def join(skip, x, flow):
            return torch.cat([skip, match_size(x, skip), match_size(flow, skip)], 1)

        x5, flow5 = self.pr5(join(feats["conv5_1"], self.deconv4(x4), self.down4(flow4)))
        _, flow6 = self.pr6(join(feats["conv6_1"], self.deconv5(x5), self.down5(flow5)))
        x3, flow3 = self.pr3(join(feats["conv3_1"], self.deconv3(x4), self.up4(flow4)))
        x2, flow2 = self.pr2(join(feats["conv2"], self.deconv2(x3), self.up3(flow3)))
        half = feats["conv1"]
        d1, u2 = match_size(self.deconv1(x2), half), match_size(self.up2(flow2), half)
        x1, flow1 = self.pr1(torch.cat([d1, u2], 1))
        d0, u1 = match_size(self.deconv0(x1), image), match_size(self.up1(flow1), image)
        _, flow0 = self.pr0(torch.cat([d0, u1], 1))
        return [flow0, flow1, flow2, flow3, flow4, flow5, flow6]
