"""FlowNetS's encoder, with the block type injected: six stride-2 stages (1/2 ... 1/64)."""

from __future__ import annotations

import torch
import torch.nn as nn

from .blocks import PlainBlock, make_block
from .layers import scaled

# name, out channels, kernel, stride -- FlowNetS's conv1 ... conv6_1.
STAGES = (
    ("conv1", 64, 7, 2),
    ("conv2", 128, 5, 2),
    ("conv3", 256, 5, 2),
    ("conv3_1", 256, 3, 1),
    ("conv4", 512, 3, 2),
    ("conv4_1", 512, 3, 1),
    ("conv5", 512, 3, 2),
    ("conv5_1", 512, 3, 1),
    ("conv6", 1024, 3, 2),
    ("conv6_1", 1024, 3, 1),
)

STAGE_NAMES = tuple(name for name, *_ in STAGES)

# The features the decoders read, by scale: 1/2 ... 1/64.
SKIPS = ("conv1", "conv2", "conv3_1", "conv4_1", "conv5_1", "conv6_1")


# "plain" keeps conv1 as FlowNetS's plain conv; "plain-STAGE" every stage through STAGE (a
# hybrid encoder: which stages' blocks hold a network on the no-motion plateau, bench/plateau.py).
STEMS = ("block", "plain", *(f"plain-{name}" for name in STAGE_NAMES[1:]))


def plain_stages(stem: str) -> int:
    """How many leading stages a stem makes FlowNetS's plain conv."""
    if stem not in STEMS:
        raise ValueError(f"unknown stem {stem!r}; known: {', '.join(STEMS)}")
    if stem == "block":
        return 0
    last = "conv1" if stem == "plain" else stem.removeprefix("plain-")
    return STAGE_NAMES.index(last) + 1


def plain_from_index(stage: str | None) -> int:
    """The first stage that `plain_from` makes FlowNetS's plain conv (len(STAGES): none)."""
    if stage is None:
        return len(STAGE_NAMES)
    if stage not in STAGE_NAMES[1:]:
        raise ValueError(f"unknown plain_from stage {stage!r}; known: {', '.join(STAGE_NAMES[1:])}")
    return STAGE_NAMES.index(stage)


class Encoder(nn.Module):
    """`stem="plain"` keeps FlowNetS's conv1 (ImageNet ResNets and ResNeXts start with a plain
    7x7 conv too): full filters over both frames where motion is first seen. `plain_from=STAGE`
    makes STAGE and every deeper stage plain (the block networks' plateau lives at 1/64)."""

    def __init__(self, *, block: str, width: float = 1.0, in_channels: int = 6, stem: str = "block",
                 group_width: int = 1, norm: str = "batch", plain_from: str | None = None) -> None:
        super().__init__()
        n_plain, tail = plain_stages(stem), plain_from_index(plain_from)
        self.channels: dict[str, int] = {}
        cin = in_channels
        for i, (name, cout, kernel, stride) in enumerate(STAGES):
            cout = scaled(cout, width)
            if i < n_plain or i >= tail:
                layer = PlainBlock(cin, cout, kernel=kernel, stride=stride)
            else:
                layer = make_block(block, cin, cout, kernel=kernel, stride=stride, group_width=group_width,
                                   norm=norm)
            self.add_module(name, layer)
            self.channels[name] = cin = cout

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        feats: dict[str, torch.Tensor] = {}
        for name, *_ in STAGES:
            x = feats[name] = getattr(self, name)(x)
        return {k: feats[k] for k in SKIPS}
