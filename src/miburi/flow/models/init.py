"""How the FlowNet family starts: the cause of FlowNet's no-motion plateau, and its fix.

PyTorch's default init (kaiming_uniform with a=sqrt(5): weight variance 1/(3 fan_in)) lets a
LeakyReLU signal shrink layer by layer, so FlowNetS's deepest features start an order of
magnitude below conv1's, and the decoder behind them is quieter still. Each sigmoid attention
(eq. 1) squeezes its input's spread up to 4x more (the sigmoid's slope at 0 is 1/4), and the
attention networks chain six of them up to the full-resolution output: there the features are
nearly constant, the flow the loss sees barely depends on the images, and the encoder gets
almost no gradient, so the networks stay at the zero-flow solution (the measurements:
docs/results.md, "The no-motion plateau", from `bench/plateau.py`).

`flownet` init keeps every layer's signal at unit scale from the start:
- convs and transposed convs: He-normal for LeakyReLU(0.1), with a stride-s transposed conv's
  true fan-in cin * (k/s)^2; biases zero;
- a layer that reads a sigmoid attention's output: 4x (Glorot & Bengio's factor for sigmoid
  units), so the attention networks' decoder carries signal like the plain one;
- attention's last layer zero, so A(x) = 0 and y = sigmoid(x) at start ("when attention(x) is
  0, the output features will be the same", sec. III-B);
- flow predictors: 0.1 / sqrt(fan-in), first flows of ~2 px rather than tens of pixels; a fine
  stage's correction (head_fine) zero, so it starts as the bilinear upsampling it refines.
`flownet-bn0` adds Goyal et al.'s zero-gamma: the last BatchNorm of every residual body (Res and
NeXt blocks) starts at 0, so each block starts as its shortcut (a plateau candidate for the
block networks, whose signal the flownet init already keeps at unit scale).
`flownet-even` starts every conv that feeds a BatchNorm at one per-element scale (that of a dense
3x3 conv over 64 channels under He init). BatchNorm makes such a conv's output independent of its
weights' scale, so only their direction learns, and Adam moves each weight by ~lr whatever its size:
under He init a small-fan-in conv (a 1x1 over the 6 input channels, a depthwise 7x7: the NeXt and
Inception blocks' convs) has large weights and so turns several times slower than a dense 3x3.
`flownet-quiet` starts every norm layer's scale at 0.2, the spread of the input and of a plain
FlowNetS's features under the flownet init: a BatchNorm resets its output to unit spread, so the
block networks' deep features start 5-10x louder than FlowNetS's (conv6_1 1.03 against 0.10,
diagnosis.json) and so does the flow their decoder predicts from them (1.6 px of image-driven
noise against 0.22).
Block networks built with `norm="none"` have no BatchNorm to tame a residual sum, so there the
last conv of every residual body starts at zero under each flownet scheme (Fixup's and SkipInit's
start: each block its shortcut).
`torch` leaves PyTorch's defaults (what every network was trained with before session 15).
"""

from __future__ import annotations

import math

import torch
import torch.nn as nn

INITS = ("flownet", "flownet-bn0", "flownet-even", "flownet-quiet", "torch")
LEAKY = 0.1

# Role tags set by the layer builders (layers.py, attention.py): what a conv is for.
PREDICT, RESAMPLE, GATE, AFTER_SIGMOID = "predict", "resample", "gate", "after_sigmoid"
CORRECTION = "correction"  # a predictor of a correction to a flow already there (head_fine): starts at 0
RESIDUAL_END = "residual_end"  # what closes a residual body: its BatchNorm, or its conv where no norm follows
NORMED = "normed"  # a conv whose output a BatchNorm normalises
EVEN_FAN_IN = 64 * 3 * 3  # flownet-even: every normed conv starts with the weights' scale of this fan-in
QUIET = 0.2  # flownet-quiet: every norm layer's scale at start, the spread of FlowNet's input (x - 0.5)


def tag(module: nn.Module, role: str) -> nn.Module:
    module.flow_role = role
    return module


def fan_in(conv: nn.Module) -> int:
    kh, kw = conv.kernel_size
    if isinstance(conv, nn.ConvTranspose2d):
        sh, sw = conv.stride
        return conv.in_channels // conv.groups * max(1, kh // sh) * max(1, kw // sw)
    return conv.in_channels // conv.groups * kh * kw


@torch.no_grad()
def init_weights(model: nn.Module, scheme: str = "flownet") -> nn.Module:
    if scheme not in INITS:
        raise ValueError(f"unknown weight init {scheme!r}; known: {', '.join(INITS)}")
    if scheme == "torch":
        return model
    gain = math.sqrt(2.0 / (1.0 + LEAKY**2))
    for conv in model.modules():
        if not isinstance(conv, (nn.Conv2d, nn.ConvTranspose2d)):
            continue
        role = getattr(conv, "flow_role", None)
        if role == RESAMPLE:
            continue  # flow up/down-sampling keeps its own init (a flow, not features)
        if role in (GATE, RESIDUAL_END, CORRECTION):  # what must start as "no change" (see the roles above)
            conv.weight.zero_()
        elif role == PREDICT:
            conv.weight.normal_(0.0, 0.1 / math.sqrt(fan_in(conv)))
        elif role == NORMED and scheme == "flownet-even":
            conv.weight.normal_(0.0, gain / math.sqrt(EVEN_FAN_IN))
        else:
            scale = 4.0 if role == AFTER_SIGMOID else 1.0
            conv.weight.normal_(0.0, scale * gain / math.sqrt(fan_in(conv)))
        if conv.bias is not None:
            conv.bias.zero_()
    if scheme == "flownet-bn0":
        for bn in model.modules():
            if isinstance(bn, nn.BatchNorm2d) and getattr(bn, "flow_role", None) == RESIDUAL_END:
                bn.weight.zero_()
    if scheme == "flownet-quiet":
        for norm in model.modules():
            if isinstance(norm, (nn.BatchNorm2d, nn.GroupNorm)):
                norm.weight.fill_(QUIET)
    return model
