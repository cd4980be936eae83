"""The bf16 conv guard: weight gradients stay right where oneDNN's bf16 kernel gives garbage."""

from __future__ import annotations

import copy

import pytest
import torch
import torch.nn as nn

from miburi.flow.convguard import GuardedConv2d, guard_bf16_strided_convs


def _weight_grads(conv: nn.Conv2d, x: torch.Tensor, g: torch.Tensor, calls: int) -> list[torch.Tensor]:
    out = []
    for _ in range(calls):
        with torch.autocast("cpu", dtype=torch.bfloat16):
            y = conv(x)
        out.append(torch.autograd.grad(y.float(), conv.weight, g)[0])
    return out


@pytest.mark.parametrize("hw", [(8, 1), (1, 1)])
def test_strided_conv_on_a_one_pixel_wide_input_gets_its_fp32_weight_gradient_under_bf16_autocast(hw):
    torch.manual_seed(0)
    net = nn.Sequential(nn.Conv2d(32, 32, 3, stride=2, padding=1, bias=False), nn.Conv2d(32, 8, 3, padding=1))
    assert guard_bf16_strided_convs(net) == 1  # only the strided conv
    conv = net[0]
    assert type(conv) is GuardedConv2d and type(net[1]) is nn.Conv2d
    assert type(copy.deepcopy(net)[0]) is GuardedConv2d
    x = torch.randn(6, 32, *hw)  # one pixel wide: oneDNN's bf16 dW reads uninitialised memory here
    g = torch.randn(6, 32, (hw[0] + 1) // 2, 1)
    want = torch.autograd.grad(conv(x), conv.weight, g)[0]
    for got in _weight_grads(conv, x, g, calls=20):
        assert torch.isfinite(got).all()
        assert torch.allclose(got, want, atol=1e-5)


def test_guarded_conv_keeps_bf16_and_its_state_dict_elsewhere():
    torch.manual_seed(0)
    plain = nn.Conv2d(8, 8, 3, stride=2, padding=1)
    guarded = copy.deepcopy(plain)
    guard_bf16_strided_convs(guarded)
    assert guarded.state_dict().keys() == plain.state_dict().keys()
    x = torch.randn(2, 8, 6, 6)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        a, b = plain(x), guarded(x)
    assert a.dtype == b.dtype == torch.bfloat16 and torch.equal(a, b)
    assert torch.equal(plain(x), guarded(x))  # outside autocast the two are one module


def test_both_trainers_guard_their_networks():
    """Flow training and TSN training (its TSN, and the flow network it trains end to end) both
    meet one-pixel-wide maps on small inputs, so both modules guard what they train."""
    from miburi.flow.augment import AugmentConfig
    from miburi.flow.models import create_model
    from miburi.flow.train import make_schedule
    from miburi.flow.train.module import FlowTrainModule
    from miburi.gesture.train import TSNTrainConfig
    from miburi.gesture.train.module import TSNTrainModule
    from miburi.gesture.tsn.model import TSN

    def guarded(net):  # some strided conv guarded, none left plain
        mods = list(net.modules())
        return (any(type(m) is GuardedConv2d for m in mods)
                and not any(type(m) is nn.Conv2d and max(m.stride) > 1 for m in mods))

    flow = FlowTrainModule(model="flownets", width=0.125, schedule=make_schedule("scaled", lr=1e-4, steps=10),
                           augment=AugmentConfig.preset("none"), seed=0)
    assert guarded(flow.model)
    tsn, net = TSN(2, backbone="small"), create_model("flownets", width=0.125)
    TSNTrainModule(TSNTrainConfig(dataset="x", flow="flownets", out="x", end_to_end=True), tsn, flow_net=net,
                   total_steps=1, classes=["on-the-left", "on-the-right"])
    assert guarded(tsn) and guarded(net)
