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
