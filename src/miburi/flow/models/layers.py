"""Small layers shared by the FlowNet family, and the padding that lets any input size in."""

from __future__ import annotations

import math

import torch
import torch.nn as nn
import torch.nn.functional as F

from .init import AFTER_SIGMOID, PREDICT, RESAMPLE, tag


def scaled(channels: int, width: float) -> int:
    """Channel count at a width multiplier, kept a multiple of 8 for fast CPU kernels."""
    if width == 1.0:
        return channels
    return max(8, int(round(channels * width / 8.0)) * 8)


def conv(cin: int, cout: int, *, kernel: int = 3, stride: int = 1, bias: bool = True) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, kernel, stride, padding=(kernel - 1) // 2, bias=bias),
        nn.LeakyReLU(0.1, inplace=True),
    )


def deconv(cin: int, cout: int) -> nn.Sequential:
    """FlowNet's 4x4/2 transposed conv (exact 2x upsampling) followed by LeakyReLU."""
    return nn.Sequential(
        nn.ConvTranspose2d(cin, cout, 4, 2, padding=1, bias=False), nn.LeakyReLU(0.1, inplace=True)
    )


def predict_flow(cin: int) -> nn.Conv2d:
    return tag(nn.Conv2d(cin, 2, 3, 1, padding=1, bias=False), PREDICT)


def upsample_flow() -> nn.ConvTranspose2d:
    return tag(nn.ConvTranspose2d(2, 2, 4, 2, padding=1, bias=False), RESAMPLE)


def after_sigmoid(layer: nn.Sequential, attention: bool) -> nn.Sequential:
    """Mark a conv block that reads a sigmoid attention's output (its init is scaled: init.py)."""
    if attention:
        tag(layer[0], AFTER_SIGMOID)
    return layer


def match_size(x: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    """Resize x to like's spatial size when they differ (only for odd sizes in side branches)."""
    if x.shape[-2:] == like.shape[-2:]:
        return x
    return F.interpolate(x, size=like.shape[-2:], mode="bilinear", align_corners=False)


def check_pair(img1: torch.Tensor, img2: torch.Tensor, *, min_size: int = 32) -> None:
    """The one shape contract of every flow method, with errors a user can act on."""
    for name, img in (("img1", img1), ("img2", img2)):
        if img.dim() != 4 or img.shape[1] != 3:
            raise ValueError(f"{name} must be (B,3,H,W) RGB, got shape {tuple(img.shape)}")
    if img1.shape != img2.shape:
        raise ValueError(f"img1 and img2 differ in shape: {tuple(img1.shape)} vs {tuple(img2.shape)}")
    h, w = img1.shape[-2:]
    if h < min_size or w < min_size:
        raise ValueError(f"images must be at least {min_size}x{min_size}, got {h}x{w}")


class Padder:
    """Pads to a multiple of `multiple` so every stride-2 stage divides evenly, then crops back.

    Replicate padding keeps border statistics close to the image's own; the padded margin is
    cropped off, so the flow is exactly at input resolution and in input pixels.
    """

    def __init__(self, shape: torch.Size, *, multiple: int = 64) -> None:
        h, w = shape[-2:]
        ph = (math.ceil(h / multiple) * multiple) - h
        pw = (math.ceil(w / multiple) * multiple) - w
        self.pad = (pw // 2, pw - pw // 2, ph // 2, ph - ph // 2)  # left, right, top, bottom
        self.size = (h, w)

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        return F.pad(x, self.pad, mode="replicate") if any(self.pad) else x

    def unpad(self, x: torch.Tensor) -> torch.Tensor:
        left, _, top, _ = self.pad
        h, w = self.size
        return x[..., top : top + h, left : left + w]
