"""The block networks' strided 1x1 convs, which oneDNN's AVX2 kernel crashes on in training."""

import subprocess
import sys

import pytest
import torch

from miburi.flow.models.blocks import StridedPointwise

# One training step of a block network in channels-last fp32 (what `miburi bench`'s training
# section runs): on an AVX2 CPU without the fix it dies with "double free or corruption" (1 thread)
# or hangs (2 threads) in jit_avx2_1x1_convolution_bwd_weights, so it runs in its own process.
STEP = """
import sys, torch
from miburi.flow.models import create_model
from miburi.flow.losses import multiscale_loss
torch.set_num_threads(1)
cl = torch.channels_last
net = create_model(sys.argv[1], width=0.5).train().to(memory_format=cl)
a, b = (torch.rand(1, 3, 96, 128).contiguous(memory_format=cl) for _ in range(2))
multiscale_loss(net(a, b), torch.randn(1, 2, 96, 128), torch.ones(1, 96, 128))[0].backward()
print("step done")
"""


@pytest.mark.slow
@pytest.mark.parametrize("name", ["flownext32", "flownetinc"])
def test_channels_last_fp32_training_step_of_block_networks_completes(name):
    run = subprocess.run([sys.executable, "-c", STEP, name], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and "step done" in run.stdout, run.stderr[-500:]


@pytest.mark.parametrize("groups", [1, 2])
def test_strided_pointwise_is_the_strided_conv(groups):
    torch.manual_seed(0)
    ours = StridedPointwise(6, 8, 1, 2, groups=groups, bias=True)
    ref = torch.nn.Conv2d(6, 8, 1, 2, groups=groups, bias=True)
    ref.load_state_dict(ours.state_dict())
    x = torch.randn(2, 6, 33, 40, requires_grad=True)
    y_ours, y_ref = ours(x), ref(x)
    assert y_ours.shape == y_ref.shape == (2, 8, 17, 20)
    torch.testing.assert_close(y_ours, y_ref)
    g = torch.randn_like(y_ref)
    (ga,) = torch.autograd.grad(y_ours, x, g)
    (gb,) = torch.autograd.grad(y_ref, x, g)
    torch.testing.assert_close(ga, gb)


def test_group_width_keeps_channels_per_group_and_plain_stem_keeps_flownets_conv1():
    from miburi.errors import MiburiError
    from miburi.flow.models import create_model

    default = create_model("flownext32", width=0.25)
    assert default.arch == {} and default.encoder.conv1.body[1][0].groups == 8  # 8 channels, depthwise
    wide = create_model("flownext32", width=0.25, group_width=4)
    assert wide.arch == {"group_width": 4}
    for name in ("conv1", "conv2", "conv6_1"):
        conv = getattr(wide.encoder, name).body[1][0]
        assert conv.in_channels // conv.groups >= 4 and conv.groups <= 32, (name, conv)
    plain = create_model("flownext32", width=0.25, stem="plain")
    conv1 = plain.encoder.conv1[0]
    assert plain.arch == {"stem": "plain"} and (conv1.in_channels, conv1.groups, conv1.kernel_size) == (6, 1, (7, 7))
    out = plain(torch.rand(1, 3, 64, 96), torch.rand(1, 3, 64, 96))
    assert out["flow"].shape == (1, 2, 64, 96)
    for bad, msg in ((dict(group_width=0), "positive integer"), (dict(stem="x"), "unknown stem"),
                     (dict(depth=3), "unknown architecture option")):
        with pytest.raises(MiburiError, match=msg):
            create_model("flownext32", width=0.25, **bad)
    with pytest.raises(MiburiError, match="grouped blocks"):
        create_model("flownets", width=0.25, group_width=4)
    with pytest.raises(MiburiError, match="takes no architecture options"):
        create_model("flownetc", width=0.25, stem="plain")


def test_a_hybrid_stem_makes_the_leading_stages_plain_and_the_rest_blocks():
    from miburi.errors import MiburiError
    from miburi.flow.models import create_model
    from miburi.flow.models.blocks import NeXtBlock, PlainBlock

    hybrid = create_model("flownext32", width=0.25, stem="plain-conv3_1")
    kinds = {name: type(getattr(hybrid.encoder, name)) for name in ("conv1", "conv2", "conv3", "conv3_1", "conv4", "conv6_1")}
    assert kinds == {"conv1": PlainBlock, "conv2": PlainBlock, "conv3": PlainBlock, "conv3_1": PlainBlock,
                     "conv4": NeXtBlock, "conv6_1": NeXtBlock}
    assert hybrid.arch == {"stem": "plain-conv3_1"}
    out = hybrid(torch.rand(1, 3, 64, 96), torch.rand(1, 3, 64, 96))
    assert out["flow"].shape == (1, 2, 64, 96)
    with pytest.raises(MiburiError, match="unknown stem"):
        create_model("flownext32", width=0.25, stem="plain-conv7")
    deep = create_model("flownext32", width=0.25, plain_from="conv6")  # the other way round: plain at 1/64
    assert [type(getattr(deep.encoder, n)) for n in ("conv5_1", "conv6", "conv6_1")] == [NeXtBlock, PlainBlock, PlainBlock]
    assert deep.arch == {"plain_from": "conv6"}
    with pytest.raises(MiburiError, match="unknown plain_from stage"):
        create_model("flownext32", width=0.25, plain_from="conv1")


def test_norm_option_replaces_the_blocks_batchnorm_and_a_normless_residual_starts_as_its_shortcut():
    from miburi.errors import MiburiError
    from miburi.flow.models import create_model
    from miburi.flow.models.blocks import NeXtBlock, ResBlock
    from miburi.flow.models.init import init_weights

    for norm, kind in (("group", torch.nn.GroupNorm), ("none", torch.nn.Identity)):
        model = create_model("flownext32", width=0.25, norm=norm)
        assert model.arch == {"norm": norm}
        assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in model.modules())
        assert isinstance(model.encoder.conv2.body[0][1], kind)
        out = model(torch.rand(2, 3, 64, 96), torch.rand(2, 3, 64, 96))
        assert out["flow"].shape == (2, 2, 64, 96) and torch.isfinite(out["flow"]).all()
    torch.manual_seed(0)
    x = torch.randn(2, 16, 16, 16)
    for block in (NeXtBlock(16, 32, kernel=3, stride=2, norm="none"), ResBlock(16, 32, kernel=3, stride=2, norm="none")):
        block = init_weights(block, "flownet").eval()
        assert block.body[-1][0].bias is not None
        torch.testing.assert_close(block(x), torch.nn.functional.leaky_relu(block.shortcut(x), 0.1))
    with pytest.raises(MiburiError, match="normalised blocks"):
        create_model("flownets", width=0.25, norm="none")
    with pytest.raises(MiburiError, match="unknown norm"):
        create_model("flownext32", width=0.25, norm="layer")
