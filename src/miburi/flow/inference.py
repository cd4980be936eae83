"""A flow network reduced to inference: BatchNorm folded, weights frozen, channels-last, bf16
where asked. Shared by every runtime (runtime.py: eager and compiled; onnx_export.py: ONNX)."""

from __future__ import annotations

import copy

import torch
import torch.nn as nn
from torch.nn.utils.fusion import fuse_conv_bn_eval

_CONVS = (nn.Conv1d, nn.Conv2d, nn.Conv3d, nn.ConvTranspose1d, nn.ConvTranspose2d, nn.ConvTranspose3d)



def fold_batchnorm(model: nn.Module) -> int:
    """In place: every Conv2d directly followed by a BatchNorm2d in a Sequential becomes one conv
    (the zoo's only conv-BN pattern). Returns how many were folded."""
    n = 0
    for seq in [m for m in model.modules() if isinstance(m, nn.Sequential)]:
        keys = list(seq._modules)
        for a, b in zip(keys, keys[1:]):
            conv, bn = seq._modules[a], seq._modules[b]
            if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d) and bn.track_running_stats:
                seq._modules[a] = fuse_conv_bn_eval(conv.eval(), bn.eval())
                seq._modules[b] = nn.Identity()
                n += 1
    return n


def relative_error(pred: torch.Tensor, ref: torch.Tensor) -> float:
    """max |pred - ref| / max |ref|: elementwise relative error is undefined where flow ~ 0."""
    scale = ref.abs().max().item()
    return (pred.float() - ref.float()).abs().max().item() / max(scale, 1e-12)


IMAGES = (("img1", 3), ("img2", 3))  # a flow network's inputs: (name, channels)


class FlowOnly(nn.Module):
    """A network reduced to what inference needs: flow in fp32, optionally computed in bf16.
    This is also the graph that compile and ONNX export trace; `inputs` names what it takes
    (two images, or a refining network's three tensors: ResidualNet)."""

    def __init__(self, net: nn.Module, *, bf16: bool = False) -> None:
        super().__init__()
        self.net, self.bf16 = net, bf16
        self.inputs, self.prior_name = IMAGES, None

    def forward(self, *tensors: torch.Tensor) -> torch.Tensor:
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.bf16):
            flow = self.net(*tensors)["flow"]
        return flow.float()


class ResidualNet(nn.Module):
    """A refining FlowNet without its OpenCV stage: (img1, img2 warped by the prior, the prior's
    extra channels) -> the residual flow, the part compile and ONNX can trace."""

    INPUTS = (("img1", 3), ("warped", 3), ("prior", 3))

    def __init__(self, net: nn.Module) -> None:
        super().__init__()
        self.net = net

    def forward(self, img1: torch.Tensor, warped: torch.Tensor, extra: torch.Tensor) -> dict:
        return self.net.residual(img1, warped, extra)


def inference_copy(model: nn.Module, *, bf16: bool, channels_last: bool = True) -> tuple[FlowOnly, int]:
    """A copy of `model` ready for inference (the caller's model is left untouched)."""
    net = copy.deepcopy(model).eval()
    for p in net.parameters():
        p.requires_grad_(False)
    folded = fold_batchnorm(net)
    if bf16:  # conv weights only: buffers (e.g. SpyNet's mean/std) keep their fp32 values
        for m in net.modules():
            if isinstance(m, _CONVS):
                m.to(torch.bfloat16)
    if channels_last:
        net = net.to(memory_format=torch.channels_last)
    return FlowOnly(net, bf16=bf16).eval(), folded


def take_prior(flow: FlowOnly) -> tuple[nn.Module | None, int]:
    """In place: the classical first stage of a refining FlowNet (flow.models.prior) taken out of
    `flow` (a copy), which becomes its ResidualNet; returns that stage and the pool factor of the
    wrappers that were around the FlowNet (the caller pools the sum). OpenCV's part then runs
    beside the traced network, in eager."""
    from .pooled import unpooled

    inner, factor = unpooled(flow.net)
    prior = getattr(inner, "prior", None)
    if prior is None:
        return None, 1
    inner.prior = None
    flow.net, flow.inputs, flow.prior_name = ResidualNet(inner), ResidualNet.INPUTS, prior.name
    return prior, factor
