"""FlowNetS's refinement decoder, optionally with attention and upsampling to full resolution.

`base`  : predictions at 1/64 ... 1/4 (FlowNetS).
`att`   : attention on the decoder features before every prediction, and two more stages
          (1/2, 1/1) because the paper's attention networks predict at full resolution.
`fine`  : FlowNetS's decoder, then 1 or 2 correcting stages with skips (head_fine).
"""

from __future__ import annotations

import torch
import torch.nn as nn

from .attention import Attention
from .head_fine import FINE_CHANNELS, FINE_SKIPS, FineStage
from .layers import after_sigmoid, deconv, match_size, predict_flow, scaled, upsample_flow


class RefineStage(nn.Module):
    """One decoder step: deconv the coarser features, concat with the skip and the upsampled flow."""

    def __init__(self, cin: int, skip: int, cout: int, *, attention: bool) -> None:
        super().__init__()
        self.deconv = after_sigmoid(deconv(cin, cout), attention)
        self.up_flow = upsample_flow()
        self.channels = skip + cout + 2
        self.attend = Attention(self.channels) if attention else nn.Identity()
        self.predict = predict_flow(self.channels)

    def forward(self, x: torch.Tensor, flow: torch.Tensor, skip: torch.Tensor | None, like: torch.Tensor):
        parts = [] if skip is None else [skip]
        parts += [match_size(self.deconv(x), like), match_size(self.up_flow(flow), like)]
        x = self.attend(torch.cat(parts, dim=1))
        return x, self.predict(x)


class BaseHead(nn.Module):
    def __init__(self, enc_channels: dict[str, int], *, width: float, attention: bool, full_res: bool,
                 fine: int = 0, image_channels: int = 6) -> None:
        super().__init__()
        if fine not in (0, 1, 2):  # on a full-resolution head FlowNet refuses them (it names the head)
            raise ValueError(f"fine must be 0, 1 (to 1/2) or 2 (to 1/1), got {fine!r}")
        c6 = enc_channels["conv6_1"]
        self.attend6 = Attention(c6) if attention else nn.Identity()
        self.predict6 = predict_flow(c6)
        stages = []
        cin = c6
        for skip, cout in (("conv5_1", 512), ("conv4_1", 256), ("conv3_1", 128), ("conv2", 64)):
            stage = RefineStage(cin, enc_channels[skip], scaled(cout, width), attention=attention)
            stages.append(stage)
            cin = stage.channels
        self.skips = ["conv5_1", "conv4_1", "conv3_1", "conv2"]
        if full_res:  # 1/2 and 1/1, without skips (as the paper's mid head, Table II)
            for cout in (64, 32):
                stage = RefineStage(cin, 0, scaled(cout, width), attention=attention)
                stages.append(stage)
                cin = stage.channels
            self.skips += [None, None]  # sized like conv1 (1/2), then like the image (1/1)
        self.stages = nn.ModuleList(stages)
        fine_stages = []
        self.fine_skips = FINE_SKIPS[:fine]
        for skip, cout in zip(self.fine_skips, FINE_CHANNELS):
            fine_stages.append(FineStage(cin, enc_channels[skip] if skip else image_channels, scaled(cout, width)))
            cin = fine_stages[-1].channels
        self.fine = nn.ModuleList(fine_stages)

    def forward(self, feats: dict[str, torch.Tensor], image: torch.Tensor) -> list[torch.Tensor]:
        x = self.attend6(feats["conv6_1"])
        flow = self.predict6(x)
        flows = [flow]
        likes = [feats.get(k) for k in self.skips[:4]] + [feats.get("conv1"), image]
        for stage, skip, like in zip(self.stages, self.skips, likes):
            s = feats[skip] if skip else None
            x, flow = stage(x, flow, s, like)
            flows.append(flow)
        for stage, skip in zip(self.fine, self.fine_skips):
            x, flow = stage(x, flow, feats[skip] if skip else image)
            flows.append(flow)
        return flows[::-1]  # finest first
