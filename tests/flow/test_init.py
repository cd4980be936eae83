"""The FlowNet init (flow/models/init.py): signal reaches the evaluated predictor from the start."""

import math

import pytest
import torch
import torch.nn as nn

from miburi.errors import MiburiError
from miburi.flow.models import create_model
from miburi.flow.models.attention import Attention
from miburi.flow.models.init import PREDICT, RESAMPLE, fan_in, init_weights


def finest_input_std(model, x1, x2) -> float:
    seen = {}
    finest = model.head.stages[-1].predict if hasattr(model.head, "stages") else model.head.pr0.predict
    hook = finest.register_forward_hook(lambda m, i, o: seen.__setitem__("std", float(i[0].std())))
    with torch.no_grad():
        model(x1, x2)
    hook.remove()
    return seen["std"]


@pytest.mark.parametrize("name", ["attflownext32", "attmidflownext32"])
def test_attention_networks_carry_signal_to_the_full_resolution_predictor(name):
    torch.manual_seed(0)
    x1 = torch.rand(2, 3, 64, 96)
    x2 = torch.roll(x1, 2, dims=-1)
    torch.manual_seed(0)
    ours = finest_input_std(create_model(name, width=0.25, init="flownet").train(), x1, x2)
    torch.manual_seed(0)
    default = finest_input_std(create_model(name, width=0.25, init="torch").train(), x1, x2)
    # behind six sigmoids PyTorch's init leaves ~0.035; ours keeps the attention outputs' ~0.2
    assert ours > 3 * default, (ours, default)
    assert ours > 0.1


def test_attention_starts_as_a_plain_sigmoid():
    att = Attention(16)
    init_weights(att)
    x = torch.randn(1, 16, 12, 20)
    assert torch.allclose(att(x), torch.sigmoid(x))


def test_first_flows_are_small_and_resamplers_keep_their_init():
    torch.manual_seed(0)
    model = create_model("flownets", width=0.25)
    x = torch.rand(1, 3, 64, 64)
    with torch.no_grad():
        flow = model(x, x)["flow"]
    assert 0 < float(flow.std()) < 3.0  # pixels: not the tens the default init gives BN networks
    roles = {getattr(m, "flow_role", None) for m in model.modules()}
    assert {PREDICT, RESAMPLE} <= roles


def test_transposed_conv_fan_in_counts_the_inputs_each_output_sees():
    deconv = nn.ConvTranspose2d(8, 4, 4, 2, 1)
    assert fan_in(deconv) == 8 * 2 * 2
    assert fan_in(nn.Conv2d(8, 4, 3, groups=2)) == 4 * 9


def test_unknown_init_is_refused():
    with pytest.raises(MiburiError, match="unknown weight init"):
        create_model("flownets", width=0.25, init="xavier")


@pytest.mark.parametrize("kind", ["res", "next32"])
def test_bn0_starts_every_residual_block_as_its_shortcut(kind):
    from miburi.flow.models.blocks import make_block
    from miburi.flow.models.init import init_weights

    torch.manual_seed(0)
    block = init_weights(make_block(kind, 16, 32, kernel=3, stride=2), "flownet-bn0").eval()
    x = torch.randn(2, 16, 12, 12)
    with torch.no_grad():
        assert torch.allclose(block(x), torch.nn.functional.leaky_relu(block.shortcut(x), 0.1), atol=1e-6)
        plain = init_weights(make_block(kind, 16, 32, kernel=3, stride=2), "flownet").eval()
        assert not torch.allclose(plain(x), torch.nn.functional.leaky_relu(plain.shortcut(x), 0.1), atol=1e-3)


def test_even_init_gives_every_normed_conv_one_scale_and_leaves_the_rest():
    from miburi.flow.models.init import EVEN_FAN_IN, NORMED

    torch.manual_seed(0)
    even = create_model("flownext32", width=0.25, init="flownet-even")
    torch.manual_seed(0)
    he = create_model("flownext32", width=0.25, init="flownet")
    target = math.sqrt(2.0 / 1.01) / math.sqrt(EVEN_FAN_IN)
    normed = [(n, m) for n, m in even.named_modules() if getattr(m, "flow_role", None) == NORMED]
    assert len(normed) >= 30  # three per NeXt block, plus the projection shortcuts
    stds = [float(m.weight.std()) for _, m in normed if m.weight.numel() >= 48]
    assert len(stds) >= 30 and all(0.6 * target < s < 1.4 * target for s in stds), stds
    first = dict(he.named_modules())["encoder.conv1.body.0.0"]  # a 1x1 over the 6 input channels
    assert float(first.weight.std()) > 5 * target  # He init: its fan-in of 6 makes it large
    for (name, a), (_, b) in zip(even.named_modules(), he.named_modules()):
        if isinstance(a, nn.ConvTranspose2d) or (isinstance(a, nn.Conv2d) and getattr(a, "flow_role", None) != NORMED):
            assert torch.equal(a.weight, b.weight), name  # head and predictors: the flownet init's


def test_normed_convs_are_exactly_those_before_a_batchnorm():
    from miburi.flow.models.init import NORMED

    net = create_model("flownetinc", width=0.25)
    for mod in net.modules():
        if isinstance(mod, nn.Sequential):
            kids = list(mod)
            for a, b in zip(kids, kids[1:]):
                if isinstance(a, nn.Conv2d):
                    assert (getattr(a, "flow_role", None) == NORMED) == isinstance(b, nn.BatchNorm2d)


def test_quiet_init_starts_the_block_networks_deep_features_and_flow_at_the_plain_networks_scale():
    from miburi.flow.models.init import QUIET

    torch.manual_seed(0)
    x1 = torch.rand(2, 3, 128, 192)
    x2 = torch.roll(x1, 2, dims=-1)

    def spreads(model):
        seen = {}
        hook = model.encoder.conv6_1.register_forward_hook(lambda m, i, o: seen.__setitem__("c6", float(o.std())))
        with torch.no_grad():
            flow = model(x1, x2)["flow"]
        hook.remove()
        return seen["c6"], float(flow.std())

    torch.manual_seed(1)
    loud = spreads(create_model("flownext32", width=0.25, init="flownet"))
    torch.manual_seed(1)
    quiet_model = create_model("flownext32", width=0.25, init="flownet-quiet")
    quiet = spreads(quiet_model)
    norms = [m for m in quiet_model.modules() if isinstance(m, nn.BatchNorm2d)]
    assert len(norms) > 30 and all(torch.all(m.weight == QUIET) for m in norms)
    plain = spreads(create_model("flownets", width=0.25, init="flownet"))
    assert loud[0] > 3 * plain[0] and loud[1] > 3 * plain[1]  # BatchNorm resets every block to unit spread
    assert quiet[0] < 3 * plain[0] and quiet[1] < 2 * plain[1]  # within the plain network's order
