"""The 17 networks of the paper as (encoder block, head) pairs, and their registration.

FlowNet's conventions: both frames are stacked (early fusion, 6 channels), and the network
predicts flow / 20 at every scale in full-resolution pixel units. The model pads any input to a
multiple of 64 and crops back, so callers never see a size restriction.
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from .encoder import Encoder
from .head_base import BaseHead
from .head_mid import MidHead
from .init import init_weights
from .layers import Padder, check_pair
from .prior import EXTRA_CHANNELS, ClassicalPrior, add_prior, coarse
from .registry import ModelInfo, register_model

DIV_FLOW = 20.0
# Architecture options beyond (block, head), off by default so every stored network loads as
# trained; a model built with others carries them in `model.arch` (saved in checkpoints and cards).
ARCH_DEFAULTS = {"stem": "block", "group_width": 1, "norm": "batch", "plain_from": None, "prior": None, "prior_scale": 1,
                 "fine": 0}
HEADS = {"base": (BaseHead, False, False), "att": (BaseHead, True, True), "mid": (MidHead, False, True), "attmid": (MidHead, True, True)}


class FlowNet(nn.Module):
    """Encoder + head. Input RGB in [0,1]; FlowNet's own normalisation (x - 0.5) is applied here."""

    def __init__(self, *, block: str, head: str, width: float = 1.0, init: str = "flownet", stem: str = "block",
                 group_width: int = 1, norm: str = "batch", plain_from: str | None = None,
                 prior: str | None = None, prior_scale: int = 1, fine: int = 0) -> None:
        super().__init__()
        if head not in HEADS:
            raise ValueError(f"unknown head {head!r}; known: {', '.join(HEADS)}")
        if isinstance(group_width, bool) or not isinstance(group_width, int) or group_width < 1:
            raise ValueError(f"group_width must be a positive integer, got {group_width!r}")
        head_cls, attention, full_res = HEADS[head]
        self.block, self.head_kind = block, head
        if isinstance(prior_scale, bool) or not isinstance(prior_scale, int) or prior_scale < 1:
            raise ValueError(f"prior_scale must be a positive integer, got {prior_scale!r}")
        if prior_scale != 1 and not prior:
            raise ValueError(f"prior_scale {prior_scale} needs a prior (the network refines it at that scale)")
        if fine and head != "base":
            raise ValueError(f"fine stages extend the base head's 1/4 prediction; the {head!r} head already "
                             f"predicts at full resolution")
        given = {"stem": stem, "group_width": group_width, "norm": norm, "plain_from": plain_from, "prior": prior,
                 "prior_scale": prior_scale, "fine": fine}
        self.arch = {k: v for k, v in given.items() if v != ARCH_DEFAULTS[k]}
        in_channels = 6 + (EXTRA_CHANNELS if prior else 0)
        self.encoder = Encoder(block=block, width=width, stem=stem, group_width=group_width, norm=norm,
                               plain_from=plain_from, in_channels=in_channels)
        fine_args = {"fine": fine, "image_channels": in_channels} if fine else {}
        self.head = head_cls(self.encoder.channels, width=width, attention=attention, full_res=full_res, **fine_args)
        init_weights(self, init)
        self.prior = ClassicalPrior(prior) if prior else None  # after init: it has no weights
        self.prior_scale = prior_scale

    def forward(self, img1: torch.Tensor, img2: torch.Tensor) -> dict:
        check_pair(img1, img2)
        if self.prior is None:
            return self.network(img1, img2)
        prior, warped, extra = self.prior(img1, img2)
        return add_prior(self.residual(img1, warped, extra), prior)

    def residual(self, img1: torch.Tensor, warped: torch.Tensor, extra: torch.Tensor) -> dict:
        """The network on a prior's inputs, at 1/prior_scale of their resolution (prior.coarse)."""
        return coarse(self.network, img1, warped, extra, scale=self.prior_scale)

    def network(self, img1: torch.Tensor, img2: torch.Tensor, extra: torch.Tensor | None = None) -> dict:
        """The network alone; with a prior, the residual given img2 warped by it and its `extra` channels."""
        padder = Padder(img1.shape, multiple=64)
        x = torch.cat([img1, img2], dim=1) - 0.5
        x = padder(x if extra is None else torch.cat([x, extra], dim=1))
        flows = [f * DIV_FLOW for f in self.head(self.encoder(x), x)]
        finest = flows[0]
        if finest.shape[-2:] != x.shape[-2:]:  # FlowNetS stops at 1/4: bilinear x4 as FlowNet does
            finest = F.interpolate(finest, size=x.shape[-2:], mode="bilinear", align_corners=False)
        return {"flow": padder.unpad(finest), "flows": flows, "padding": padder.pad}


# Paper Table III: params, TITAN X seconds and FlyingChairs EPE, where reported.
_PAPER = {
    "flownets": ("FlowNetS", 38.5e6, 0.080, 2.71),
    "flownext32": ("FlowNeXt32", 33.8e6, 0.066, 2.58),
    "flownext64": ("FlowNeXt64", 49.3e6, 0.071, 2.70),
    "flownetres": ("FlowNetRes", 52.2e6, 0.055, 2.26),
    "flownetinc": ("FlowNetInc", 25.9e6, 0.044, 2.27),
    "attflownext32": ("AttFlowNeXt32", 26.8e6, 0.060, 1.94),
    "attflownext64": ("AttFlowNeXt64", 42.3e6, 0.074, 1.62),
    "midflownext32": ("MidFlowNeXt32", 51.2e6, 0.055, 1.74),
    "midflownext64": ("MidFlowNeXt64", 66.8e6, 0.076, 1.48),
    "attmidflownext32": ("AttMidFlowNeXt32", 48.4e6, 0.074, 1.51),
    "attmidflownext64": ("AttMidFlowNeXt64", 64.0e6, 0.092, 1.60),
}
_BLOCK_NAMES = {"res": "NetRes", "inc": "NetInc", "next32": "NeXt32", "next64": "NeXt64"}


def _register(name: str, block: str, head: str) -> None:
    paper_name, params, seconds, chairs = _PAPER.get(name, (None, None, None, None))
    if paper_name is None:
        prefix = {"base": "", "att": "Att", "mid": "Mid", "attmid": "AttMid"}[head]
        paper_name = f"{prefix}Flow{_BLOCK_NAMES[block]}"

    def build(*, width: float = 1.0, init: str = "flownet", **arch) -> FlowNet:
        unknown = set(arch) - set(ARCH_DEFAULTS)
        if unknown:
            raise ValueError(f"unknown architecture option(s) {', '.join(sorted(unknown))}; known: {', '.join(ARCH_DEFAULTS)}")
        return FlowNet(block=block, head=head, width=width, init=init, **arch)

    build.__doc__ = f"{paper_name}: {block} encoder blocks, {head} head."
    register_model(ModelInfo(name, build, paper_name, params, seconds, chairs, tags=(block, head)))


_register("flownets", "s", "base")
for _head in ("base", "att", "mid", "attmid"):
    for _block in ("res", "inc", "next32", "next64"):
        _prefix = "" if _head == "base" else _head
        _suffix = {"res": "netres", "inc": "netinc", "next32": "next32", "next64": "next64"}[_block]
        _register(f"{_prefix}flow{_suffix}", _block, _head)
