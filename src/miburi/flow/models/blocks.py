"""Encoder block types: the one thing that differs between FlowNetS, -Res, -Inc and -NeXt.

Every block maps (B, cin, H, W) -> (B, cout, H/stride, W/stride) and is built by
``make_block(kind, cin, cout, kernel=k, stride=s)``. `s` is FlowNetS's plain conv; the others are
the ImageNet blocks the paper names, with their BatchNorm (folded into the conv at inference).
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from .init import NORMED, RESIDUAL_END, tag


class StridedPointwise(nn.Conv2d):
    """A 1x1 conv with stride s, computed as the stride-1 conv of every s-th pixel: the same
    numbers and parameters, without oneDNN's AVX2 strided-1x1 backward-weights kernel, which
    crashes (double free, or hangs on 2 threads) for channels-last fp32 inputs of fewer than 8
    channels in torch 2.13 (the 6-channel image pair of every block network's first shortcut)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        sh, sw = self.stride
        return F.conv2d(x[:, :, ::sh, ::sw], self.weight, self.bias, groups=self.groups)


NORMS = ("batch", "group", "none")


def _norm(channels: int, norm: str) -> nn.Module:
    """BatchNorm (the ImageNet blocks'), GroupNorm (batch-independent statistics, for the tiny
    maps of the deep stages), or none (the conv keeps its bias, as in FlowNetS)."""
    if norm == "batch":
        return nn.BatchNorm2d(channels)
    if norm == "group":
        return nn.GroupNorm(_groups(channels, 8, 4), channels)
    return nn.Identity()


def _cbr(cin: int, cout: int, kernel: int, stride: int = 1, groups: int = 1, act: bool = True,
         norm: str = "batch") -> nn.Sequential:
    kind = StridedPointwise if kernel == 1 and stride > 1 else nn.Conv2d
    conv = kind(cin, cout, kernel, stride, (kernel - 1) // 2, groups=groups, bias=norm == "none")
    layers: list[nn.Module] = [tag(conv, NORMED) if norm != "none" else conv, _norm(cout, norm)]
    if act:
        layers.append(nn.LeakyReLU(0.1, inplace=True))
    return nn.Sequential(*layers)


def _residual_end(body: nn.Sequential, norm: str) -> None:
    """Tag what closes a residual body: its norm layer, or without one its conv (which the
    flownet init then starts at zero, so each block starts as its shortcut and depth does not
    multiply the signal's variance)."""
    last = body[-1]
    tag(last[1] if norm != "none" else last[0], RESIDUAL_END)


def _shortcut(cin: int, cout: int, stride: int, norm: str = "batch") -> nn.Module:
    if cin == cout and stride == 1:
        return nn.Identity()
    return _cbr(cin, cout, 1, stride, act=False, norm=norm)


class PlainBlock(nn.Sequential):
    """FlowNetS: conv + LeakyReLU(0.1), with bias and no normalisation."""

    def __init__(self, cin: int, cout: int, *, kernel: int, stride: int) -> None:
        super().__init__(nn.Conv2d(cin, cout, kernel, stride, (kernel - 1) // 2), nn.LeakyReLU(0.1, inplace=True))


class ResBlock(nn.Module):
    """ResNet basic block; the first conv keeps FlowNetS's kernel so the receptive field matches."""

    def __init__(self, cin: int, cout: int, *, kernel: int, stride: int, norm: str = "batch") -> None:
        super().__init__()
        self.body = nn.Sequential(_cbr(cin, cout, kernel, stride, norm=norm), _cbr(cout, cout, 3, act=False, norm=norm))
        _residual_end(self.body, norm)
        self.shortcut = _shortcut(cin, cout, stride, norm)
        self.act = nn.LeakyReLU(0.1, inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(self.body(x) + self.shortcut(x))


def _groups(channels: int, cardinality: int, group_width: int = 1) -> int:
    """Largest group count <= cardinality dividing channels, with at least `group_width` channels
    per group where the bottleneck has them (1: narrow variants keep the cardinality)."""
    g = max(1, min(cardinality, channels // group_width))
    while channels % g:
        g -= 1
    return g


class NeXtBlock(nn.Module):
    """ResNeXt bottleneck: 1x1 reduce, grouped kxk (cardinality paths), 1x1 expand, residual.

    "32x4d" uses a bottleneck half as wide as the output, "64x4d" one as wide as the output,
    as in ResNeXt-50 32x4d and ResNeXt-101 64x4d. FlowNet's stages are narrower than ResNeXt's, so
    with 32 paths the first ones are depthwise; `group_width` keeps that many channels per path
    instead (ResNeXt's "4d"), fewer paths where the bottleneck is narrow.
    """

    def __init__(self, cin: int, cout: int, *, kernel: int, stride: int, cardinality: int = 32,
                 group_width: int = 1, norm: str = "batch") -> None:
        super().__init__()
        mid = cout // 2 if cardinality <= 32 else cout
        self.body = nn.Sequential(
            _cbr(cin, mid, 1, norm=norm),
            _cbr(mid, mid, kernel, stride, groups=_groups(mid, cardinality, group_width), norm=norm),
            _cbr(mid, cout, 1, act=False, norm=norm),
        )
        _residual_end(self.body, norm)
        self.shortcut = _shortcut(cin, cout, stride, norm)
        self.act = nn.LeakyReLU(0.1, inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(self.body(x) + self.shortcut(x))


class InceptionBlock(nn.Module):
    """Inception-v2 style block: 1x1, 1x1->kxk, 1x1->3x3->3x3 and pool->1x1 paths, concatenated.

    Each path carries a quarter of the output channels; the stride sits in each path's last
    spatial op so the block downsamples like the conv it replaces.
    """

    def __init__(self, cin: int, cout: int, *, kernel: int, stride: int, norm: str = "batch") -> None:
        super().__init__()
        q = cout // 4
        widths = [q, q, q, cout - 3 * q]
        red = max(8, q // 2)
        self.paths = nn.ModuleList(
            [
                _cbr(cin, widths[0], 1, stride, norm=norm),
                nn.Sequential(_cbr(cin, red, 1, norm=norm), _cbr(red, widths[1], kernel, stride, norm=norm)),
                nn.Sequential(_cbr(cin, red, 1, norm=norm), _cbr(red, red, 3, norm=norm),
                              _cbr(red, widths[2], 3, stride, norm=norm)),
                nn.Sequential(nn.AvgPool2d(3, stride, 1, count_include_pad=False), _cbr(cin, widths[3], 1, norm=norm)),
            ]
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.cat([p(x) for p in self.paths], dim=1)


BLOCKS = {
    "s": PlainBlock,
    "res": ResBlock,
    "inc": InceptionBlock,
    "next32": lambda cin, cout, **kw: NeXtBlock(cin, cout, cardinality=32, **kw),
    "next64": lambda cin, cout, **kw: NeXtBlock(cin, cout, cardinality=64, **kw),
}


GROUPED = ("next32", "next64")


def make_block(kind: str, cin: int, cout: int, *, kernel: int, stride: int, group_width: int = 1,
               norm: str = "batch") -> nn.Module:
    if kind not in BLOCKS:
        raise ValueError(f"unknown block type {kind!r}; known: {', '.join(BLOCKS)}")
    if norm not in NORMS:
        raise ValueError(f"unknown norm {norm!r}; known: {', '.join(NORMS)}")
    kw = {} if norm == "batch" else {"norm": norm}
    if kw and kind == "s":
        raise ValueError(f"norm applies to the normalised blocks (res, inc, {', '.join(GROUPED)}), not {kind!r}")
    if group_width != 1:
        if kind not in GROUPED:
            raise ValueError(f"group_width applies to grouped blocks ({', '.join(GROUPED)}), not {kind!r}")
        kw["group_width"] = group_width
    return BLOCKS[kind](cin, cout, kernel=kernel, stride=stride, **kw)
