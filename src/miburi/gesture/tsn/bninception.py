"""BN-Inception (Inception-v2 with batch norm), TSN's backbone.

Layer names, shapes and pooling follow the tf_model_zoo / Cadene ``bninception`` that TSN loads
(``conv1_7x7_s2``, ``inception_3a_1x1_bn``, ...), so a public ImageNet state dict fits this module
key for key and `TSN.init_from_rgb` can turn it into a flow network. The stride-2 pool branches
of 3c/4e are padded like their conv branches (not ceil-mode) so odd feature sizes (112 px input) work. Convolutions keep their
biases as in those (Caffe-converted) weights. The classifier is not part of the backbone: it
outputs the 1024-d globally pooled feature, at any input size (adaptive pooling, not 7x7).
"""

from __future__ import annotations

import torch
import torch.nn as nn

FEATURES = 1024

# (name, 1x1, (3x3 reduce, 3x3), (double reduce, double 3x3), pool kind, pool proj, stride)
# stride 2 blocks (3c, 4e) have no 1x1 branch and an unprojected max-pool branch.
BLOCKS: tuple[tuple, ...] = (
    ("3a", 64, (64, 64), (64, 96), "avg", 32, 1),
    ("3b", 64, (64, 96), (64, 96), "avg", 64, 1),
    ("3c", 0, (128, 160), (64, 96), "max", 0, 2),
    ("4a", 224, (64, 96), (96, 128), "avg", 128, 1),
    ("4b", 192, (96, 128), (96, 128), "avg", 128, 1),
    ("4c", 160, (128, 160), (128, 160), "avg", 128, 1),
    ("4d", 96, (128, 192), (160, 192), "avg", 128, 1),
    ("4e", 0, (128, 192), (192, 256), "max", 0, 2),
    ("5a", 352, (192, 320), (160, 224), "avg", 128, 1),
    ("5b", 352, (192, 320), (192, 224), "max", 128, 1),
)


class BNInception(nn.Module):
    """Inception-v2 feature extractor; ``in_channels`` = 10 for a stack of 5 flow fields."""

    def __init__(self, in_channels: int = 3) -> None:
        super().__init__()
        self.in_channels = int(in_channels)
        self.out_features = FEATURES
        self._conv("conv1_7x7_s2", self.in_channels, 64, 7, stride=2)
        self.pool1_3x3_s2 = nn.MaxPool2d(3, stride=2, ceil_mode=True)
        self._conv("conv2_3x3_reduce", 64, 64, 1)
        self._conv("conv2_3x3", 64, 192, 3)
        self.pool2_3x3_s2 = nn.MaxPool2d(3, stride=2, ceil_mode=True)
        self._blocks: list[tuple] = []
        cin = 192
        for name, c1, (r3, c3), (rd, cd), pool, proj, stride in BLOCKS:
            p = f"inception_{name}"
            if c1:
                self._conv(f"{p}_1x1", cin, c1, 1)
            self._conv(f"{p}_3x3_reduce", cin, r3, 1)
            self._conv(f"{p}_3x3", r3, c3, 3, stride=stride)
            self._conv(f"{p}_double_3x3_reduce", cin, rd, 1)
            self._conv(f"{p}_double_3x3_1", rd, cd, 3)
            self._conv(f"{p}_double_3x3_2", cd, cd, 3, stride=stride)
            if stride == 2:
                # padded like the strided convs beside it, so the branches agree at any input size
                setattr(self, f"{p}_pool", nn.MaxPool2d(3, stride=2, padding=1))
            elif pool == "max":
                setattr(self, f"{p}_pool", nn.MaxPool2d(3, stride=1, padding=1, ceil_mode=True))
            else:
                setattr(self, f"{p}_pool", nn.AvgPool2d(3, stride=1, padding=1, ceil_mode=True, count_include_pad=True))
            if proj:
                self._conv(f"{p}_pool_proj", cin, proj, 1)
            self._blocks.append((p, bool(c1), bool(proj)))
            cin = c1 + c3 + cd + (proj or cin)
        assert cin == FEATURES, cin
        self.global_pool = nn.AdaptiveAvgPool2d(1)

    def _conv(self, name: str, cin: int, cout: int, k: int, *, stride: int = 1) -> None:
        setattr(self, name, nn.Conv2d(cin, cout, k, stride=stride, padding=k // 2))
        setattr(self, f"{name}_bn", nn.BatchNorm2d(cout))

    def _unit(self, name: str, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(getattr(self, f"{name}_bn")(getattr(self, name)(x)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(N, in_channels, H, W) -> (N, 1024)."""
        x = self.pool1_3x3_s2(self._unit("conv1_7x7_s2", x))
        x = self._unit("conv2_3x3", self._unit("conv2_3x3_reduce", x))
        x = self.pool2_3x3_s2(x)
        for p, has_1x1, has_proj in self._blocks:
            out = [self._unit(f"{p}_1x1", x)] if has_1x1 else []
            out.append(self._unit(f"{p}_3x3", self._unit(f"{p}_3x3_reduce", x)))
            d = self._unit(f"{p}_double_3x3_1", self._unit(f"{p}_double_3x3_reduce", x))
            out.append(self._unit(f"{p}_double_3x3_2", d))
            pooled = getattr(self, f"{p}_pool")(x)
            out.append(self._unit(f"{p}_pool_proj", pooled) if has_proj else pooled)
            x = torch.cat(out, dim=1)
        return self.global_pool(x).flatten(1)

    @property
    def first_conv(self) -> nn.Conv2d:
        return self.conv1_7x7_s2
