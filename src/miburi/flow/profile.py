"""Counting work: parameters and FLOPs (2 per multiply-add, as torch's FlopCounterMode counts)."""

from __future__ import annotations

import torch
import torch.nn as nn
from torch.utils.flop_counter import FlopCounterMode


def count_params(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


@torch.no_grad()
def count_flops(model: nn.Module, *, height: int = 384, width: int = 512) -> float:
    """FLOPs of one forward on a (1,3,H,W) pair; 0 for modules with no tensor ops (classical)."""
    x = torch.rand(1, 3, height, width)
    with FlopCounterMode(display=False) as counter:
        model.eval()(x, x)
    return float(counter.get_total_flops())
