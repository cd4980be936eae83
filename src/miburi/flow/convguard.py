"""A guard for a oneDNN bug that poisons bf16 training on CPUs with bf16 units.

Under CPU bf16 autocast (torch 2.13, AVX512-BF16), a strided Conv2d on an input one pixel wide
returns garbage weight gradients: values up to 1e38 or NaN, different on every call (read from
uninitialised memory). The forward pass and the input gradient are right. Tiny inputs reach such
shapes: the last stage of a 16 px TSN crop, or the attention block at 1/64 on crops <= 128 px.
With Adam's normalised steps one such gradient is enough to make every later loss NaN.

A guarded conv runs in fp32 when its input is one pixel wide or high (only wide was seen to
fail; high is guarded too, as it costs nothing). Every other input takes the normal bf16 path.
"""

from __future__ import annotations

import torch
import torch.nn as nn


class GuardedConv2d(nn.Conv2d):
    """nn.Conv2d that leaves autocast for inputs one pixel wide or high. Same state dict."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if 1 in x.shape[-2:] and torch.is_autocast_enabled(x.device.type):
            with torch.autocast(x.device.type, enabled=False):
                return super().forward(x.float())
        return super().forward(x)


def guard_bf16_strided_convs(model: nn.Module) -> int:
    """Guard, in place, every plain strided Conv2d of `model`; returns how many. The class is
    swapped rather than `forward` patched, so deep copies and pickles stay guarded and use
    their own weights."""
    n = 0
    for m in model.modules():
        if type(m) is nn.Conv2d and max(m.stride) > 1:
            m.__class__ = GuardedConv2d
            n += 1
    return n
