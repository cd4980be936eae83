"""A classical first stage under a FlowNet: the network refines DIS's field instead of starting from zero.

Why: on gesture footage FlowNetS's error sits on the limbs' 1-4 px motion, which DIS's patch
search finds better at a few ms per pair on a CPU, while on the still pixels the network is
the better one (docs/results.md, issue 19). FlowNet 2.0 stacks networks: each sees image 1,
image 2 warped by the estimate so far, that estimate and the brightness error left by it, and
its output is added to the estimate. Here the first stage is classical and the network predicts
the residual at every scale. The flow and the error are needed: given only the warped image, a
network cannot see DIS's spurious motion on a flat wall (nothing is misaligned there), and it
stayed at DIS-fast's error in 1,000 steps (docs/results.md). Those 3 input channels are the
only weights a prior adds; a plain network's weights start one with them at zero.
"""

from __future__ import annotations

import cv2
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from miburi.flow.classical import create_classical, list_classical
from miburi.flow.losses import DIV_FLOW, SCALE_WEIGHTS
from miburi.flow.warp import backward_warp


def list_priors() -> list[str]:
    """Classical methods a FlowNet can refine ("zero" would be the plain network)."""
    return [name for name in list_classical() if name != "zero"]


class ClassicalPrior(nn.Module):
    """``(img1, img2) -> (prior flow, img2 warped back by it, the network's extra inputs)``; no
    gradient flows into OpenCV."""

    def __init__(self, name: str) -> None:
        super().__init__()
        if name not in list_priors():
            raise ValueError(f"unknown flow prior {name!r}; known: {', '.join(list_priors())}")
        self.name = name
        self.method = create_classical(name)  # on OpenCV's thread count, as the pipeline sets it

    def extra_repr(self) -> str:
        return f"name={self.name!r}"

    @torch.no_grad()
    def forward(self, img1: torch.Tensor, img2: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(prior flow in px, img2 warped back by it, the EXTRA_CHANNELS the network also reads)."""
        flow = self.method(img1, img2)["flow"].to(img1.dtype)
        warped = remap_back(img2, flow)
        error = (img1 - warped).abs().mean(dim=1, keepdim=True)
        return flow, warped, torch.cat([flow / DIV_FLOW, error], dim=1)


def remap_back(img: torch.Tensor, flow: torch.Tensor) -> torch.Tensor:
    """`backward_warp(img, flow)` (bilinear, zeros outside) by OpenCV's remap: half grid_sample's
    time on a CPU, where this stage lives anyway (no gradient is needed through the prior)."""
    if img.device.type != "cpu" or img.dtype != torch.float32:
        return backward_warp(img, flow, exact=False)[0]
    h, w = img.shape[-2:]
    xs, ys = np.arange(w, dtype=np.float32)[None, :], np.arange(h, dtype=np.float32)[:, None]
    out = torch.empty_like(img, memory_format=torch.contiguous_format)
    for i in range(img.shape[0]):
        u, v = flow[i].float().numpy()
        src = np.ascontiguousarray(img[i].permute(1, 2, 0).numpy())
        dst = cv2.remap(src, xs + u, ys + v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        out[i] = torch.from_numpy(dst.reshape(h, w, -1)).permute(2, 0, 1)
    return out


EXTRA_CHANNELS = 3  # the prior flow / DIV_FLOW (FlowNet's scale) and the brightness error


def widen_input(state: dict[str, torch.Tensor], model: nn.Module) -> dict[str, torch.Tensor]:
    """A plain network's weights for a refining one: each tensor that has EXTRA_CHANNELS fewer
    input channels than the model's (the first conv) gets zero weights for them, so the refining
    network starts out computing what the plain one did on (image 1, warped image 2)."""
    own = model.state_dict()
    out = dict(state)
    for key, value in state.items():
        want = own.get(key)
        if want is not None and value.ndim == 4 and want.ndim == 4 and value.shape[0] == want.shape[0] \
                and value.shape[2:] == want.shape[2:] and want.shape[1] - value.shape[1] == EXTRA_CHANNELS:
            zeros = value.new_zeros(value.shape[0], EXTRA_CHANNELS, *value.shape[2:])
            out[key] = torch.cat([value, zeros], dim=1)
    return out


def coarse(network, img1: torch.Tensor, warped: torch.Tensor, extra: torch.Tensor, *, scale: int) -> dict:
    """`network(img1, warped, extra)` on inputs downsampled by `scale`, its output in full-resolution
    pixels: "flow" upsampled to the input, "flows" and "padding" in the padded full-resolution frame
    the loss pools the ground truth in, and "scale_weights" keeping the network's own loss weight
    per scale of ITS input (1/4 of a half-size input is 1/8 of the full one).

    Why: the prior keeps the full-resolution detail (the limbs), and the residual the network adds
    should be smooth where it matters (still pixels, DIS's noise), so at scale 2 the network costs
    about half as much (docs/results.md, issue 19, measures what that costs in error)."""
    if scale == 1:
        return network(img1, warped, extra)
    h, w = img1.shape[-2:]
    if h % scale or w % scale:
        raise ValueError(f"a prior_scale {scale} network needs a size divisible by {scale}, got {w}x{h}")
    size = (h // scale, w // scale)

    def down(t: torch.Tensor) -> torch.Tensor:  # bilinear at half-pixel centres: for 2, the 2x2 mean
        return F.interpolate(t, size=size, mode="bilinear", align_corners=False)

    small_extra = down(extra)
    small_extra = torch.cat([small_extra[:, :2] / scale, small_extra[:, 2:]], dim=1)  # flow in the small grid's px
    out = network(down(img1), down(warped), small_extra)
    flow = F.interpolate(out["flow"], size=(h, w), mode="bilinear", align_corners=False) * scale
    weights = out.get("scale_weights") or SCALE_WEIGHTS
    return {**out, "flow": flow, "flows": [f * scale for f in out["flows"]],
            "padding": tuple(int(p) * scale for p in out["padding"]),
            "scale_weights": {factor * scale: weight for factor, weight in weights.items()}}


def add_prior(out: dict, prior: torch.Tensor) -> dict:
    """A residual network's output plus its prior: at full resolution for "flow" (so DIS's detail
    survives the network's coarse output) and average-pooled to each scale of "flows", in the
    padded frame the loss compares them in. The full-resolution sum leads "flows" too, with the
    finest scale's loss weight: a loss on the pooled scales alone cannot see a coarse residual,
    upsampled, bleed a wall's correction into a thin limb's sharp prior."""
    pad = tuple(int(p) for p in out.get("padding", (0, 0, 0, 0)))
    padded = F.pad(prior, pad, mode="replicate") if any(pad) else prior
    flows = []
    for f in out["flows"]:
        factor = padded.shape[-2] // f.shape[-2]
        flows.append(f + (F.avg_pool2d(padded, factor) if factor > 1 else padded))
    finest = out["flows"][0]
    weights = dict(out.get("scale_weights") or SCALE_WEIGHTS)
    if finest.shape[-2:] != padded.shape[-2:]:
        flows.insert(0, padded + F.interpolate(finest, size=padded.shape[-2:], mode="bilinear", align_corners=False))
        weights.setdefault(1, SCALE_WEIGHTS[1])
    return {**out, "flow": out["flow"] + prior, "flows": flows, "prior": prior, "scale_weights": weights}
