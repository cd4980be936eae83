import pytest
import torch

from miburi.errors import MiburiError
from miburi.flow.methods import load_method
from miburi.flow.pooled import PooledFlow, pool_flow


def test_pool_flow_is_block_mean_in_coarse_pixels():
    flow = torch.arange(2 * 4 * 6, dtype=torch.float32).reshape(1, 2, 4, 6)
    out = pool_flow(flow, 2)
    assert out.shape == (1, 2, 2, 3)
    assert out[0, 0, 0, 0] == flow[0, 0, :2, :2].mean() / 2
    assert pool_flow(flow, 1) is flow
    with pytest.raises(ValueError):
        pool_flow(flow, 8)


def test_load_method_pool_wraps_and_keeps_gradients():
    net = load_method("flownets", width=0.125, pool=2)
    assert isinstance(net, PooledFlow) and net.model_name == "flownets" and net.width == 0.125
    a = torch.rand(1, 3, 64, 64, requires_grad=True)
    out = net.train()(a, torch.rand(1, 3, 64, 64))["flow"]
    assert out.shape == (1, 2, 32, 32)
    out.abs().mean().backward()
    assert a.grad is not None and any(p.grad is not None for p in net.parameters())
    assert load_method("dis-fast", pool=4)(torch.rand(1, 3, 48, 64), torch.rand(1, 3, 48, 64))["flow"].shape == (1, 2, 12, 16)
    with pytest.raises(MiburiError, match="pool"):
        load_method("dis-fast", pool=0)


def test_another_method_can_be_given_the_same_pooling():
    """`miburi run --flow X` over a model trained on pooled flow must pool X the same way."""
    from miburi.flow.methods import load_method, post_steps
    from miburi.flow.pooled import PooledFlow

    m = load_method("dis-fast", pool=2)
    assert post_steps(m) == {"pool": 2} and post_steps(load_method("dis-fast")) == {"pool": 1}
    other = load_method("farneback", **post_steps(m))
    assert isinstance(other, PooledFlow) and other.factor == 2
