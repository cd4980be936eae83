"""TSN's flow branch: backbones, partial BN, cross-modality init, sampling, transforms."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from miburi.errors import DataError, MiburiError
from miburi.gesture.layout import CLASSES
from miburi.gesture.tsn import TSN, BNInception, SmallFlowNet
from miburi.gesture.tsn.flowstack import eval_stacks, stack_fields
from miburi.gesture.tsn.sampling import eval_offsets, snippet_fields, train_offsets
from miburi.gesture.tsn.transforms import center_crop, flip, mirror_labels, multiscale_crop, normalize, ten_crop, train_transform

BNINCEPTION_10CH = 10_292_192  # backbone only; the 3-channel one is 10,270,240 (TSN's ImageNet model minus fc)


pytestmark = pytest.mark.usefixtures("one_thread")


def _params(m: torch.nn.Module) -> int:
    return sum(p.numel() for p in m.parameters())


def test_bninception_shapes_and_parameter_count():
    net = BNInception(in_channels=10).eval()
    assert _params(net) == BNINCEPTION_10CH
    assert _params(BNInception(in_channels=3)) == 10_270_240
    with torch.no_grad():
        for side in (224, 112):  # 112 gives odd 7x7 maps before 4e: the padded pool branch must agree
            assert net(torch.randn(1, 10, side, side)).shape == (1, 1024)
    tsn = TSN(11, backbone="bninception")
    assert _params(tsn) == BNINCEPTION_10CH + 1024 * 11 + 11
    with torch.no_grad():
        assert tsn.eval()(torch.randn(1, 3, 10, 96, 96)).shape == (1, 11)


def test_small_backbone_shapes():
    net = SmallFlowNet(10).eval()
    assert _params(net) < 2_000_000
    tsn = TSN(4, backbone="small", segments=3).eval()
    with torch.no_grad():
        out = tsn(torch.randn(2, 3, 10, 112, 112))
        probs = tsn.predict(torch.randn(2, 25, 10, 112, 112))
    assert out.shape == (2, 4) and probs.shape == (2, 4)
    assert torch.allclose(probs.sum(-1), torch.ones(2), atol=1e-5)
    with pytest.raises(MiburiError):
        TSN(4, backbone="resnet9000")


def test_cross_modality_init_averages_rgb_conv1():
    rgb = BNInception(in_channels=3).state_dict()
    rgb = {f"module.{k}": v for k, v in rgb.items()}  # as saved by a DataParallel wrapper
    rgb["fc.weight"] = torch.zeros(1000, 1024)  # the ImageNet classifier is ignored
    tsn = TSN(10, backbone="bninception")
    fc_before = tsn.fc.weight.clone()
    loaded = tsn.init_from_rgb(rgb)
    w = tsn.base.conv1_7x7_s2.weight
    expect = rgb["module.conv1_7x7_s2.weight"].mean(dim=1, keepdim=True).expand(-1, 10, -1, -1)
    assert w.shape == (64, 10, 7, 7) and torch.equal(w, expect)
    assert torch.equal(tsn.base.inception_5b_pool_proj.weight, rgb["module.inception_5b_pool_proj.weight"])
    assert torch.equal(tsn.fc.weight, fc_before)
    assert "conv1_7x7_s2_bn.running_var" in loaded
    with pytest.raises(MiburiError, match="not a bninception"):
        tsn.init_from_rgb({"conv1.weight": torch.zeros(64, 3, 7, 7)})


def test_partial_bn_freezes_all_but_first_bn():
    tsn = TSN(3, backbone="small", partial_bn=True)
    # make the statistics non-trivial, as after pre-training
    for bn in tsn.bn_layers():
        bn.running_mean.uniform_(-1, 1)
        bn.running_var.uniform_(0.5, 2)
    bns = tsn.bn_layers()
    before = [(b.running_mean.clone(), b.running_var.clone()) for b in bns]
    tsn.train()
    assert bns[0].training and all(not b.training for b in bns[1:])
    assert bns[0].weight.requires_grad and bns[0].bias.requires_grad
    assert all(not p.requires_grad for b in bns[1:] for p in b.parameters())
    tsn(torch.randn(2, 3, 10, 48, 48) * 5)
    assert not torch.equal(bns[0].running_mean, before[0][0])  # the first BN adapts to flow
    for b, (m, v) in zip(bns[1:], before[1:]):
        assert torch.equal(b.running_mean, m) and torch.equal(b.running_var, v)
    assert all(p.requires_grad for p in tsn.base.conv1.parameters())  # convs still train
    tsn.set_partial_bn(False)
    assert all(b.training and b.weight.requires_grad for b in tsn.bn_layers())


def test_bninception_first_bn_is_conv1s():
    tsn = TSN(3, backbone="bninception", partial_bn=True).train()
    assert tsn.bn_layers()[0] is tsn.base.conv1_7x7_s2_bn and tsn.base.conv1_7x7_s2_bn.training
    assert not tsn.base.conv2_3x3_reduce_bn.training


@pytest.mark.parametrize("fields", [1, 2, 3, 7, 14, 15, 200])
def test_sampling_never_leaves_the_clip(fields):
    rng = np.random.default_rng(0)
    for _ in range(20):
        off = train_offsets(fields, 3, length=5, rng=rng)
        idx = snippet_fields(off, fields, length=5)
        assert off.shape == (3,) and idx.shape == (3, 5)
        assert idx.min() >= 0 and idx.max() <= fields - 1 and np.all(np.diff(off) >= 0)
    idx = snippet_fields(eval_offsets(fields, 25), fields)
    assert idx.shape == (25, 5) and idx.min() >= 0 and idx.max() <= fields - 1


def test_sampling_segments_and_short_clip_repetition():
    rng = np.random.default_rng(1)
    off = train_offsets(100, 3, length=5, rng=rng)  # 96 starts in 3 segments of 32
    assert all(32 * k <= o < 32 * (k + 1) for k, o in enumerate(off))
    assert list(eval_offsets(100, 4)) == [12, 36, 60, 84]
    idx = snippet_fields(train_offsets(2, 3, length=5, rng=rng), 2)  # 3 frames: fields repeat
    assert set(idx.ravel()) <= {0, 1} and (idx[:, -1] == 1).all()
    with pytest.raises(DataError):
        train_offsets(0, 3)


def test_flip_negates_x_flow_and_mirrors():
    x = torch.zeros(2, 10, 4, 6)
    x[:, 0::2] = torch.arange(6.0)  # x-flow varies along the width
    x[:, 1::2] = 2.0
    y = flip(x)
    assert torch.equal(y[:, 0::2], -torch.arange(6.0).flip(0).expand(2, 5, 4, 6))
    assert torch.equal(y[:, 1::2], x[:, 1::2])
    assert torch.equal(flip(y), x)


def test_flip_swaps_only_mirror_image_gestures():
    m = mirror_labels(CLASSES)
    left, right = CLASSES.index("on-the-left"), CLASSES.index("on-the-right")
    assert m[left] == right and m[right] == left
    assert all(m[i] == i for i in range(len(CLASSES)) if i not in (left, right))
    assert mirror_labels(["a", "b"]) == [0, 1]


def test_transforms_shapes_and_normalisation():
    assert float(normalize(torch.tensor(20.0))) == pytest.approx(127.5)
    assert float(normalize(torch.tensor(-99.0))) == pytest.approx(-127.5)  # clipped like the JPEG cache
    x = torch.randn(3, 10, 256, 340)
    rng = np.random.default_rng(0)
    assert multiscale_crop(x, 224, rng).shape == (3, 10, 224, 224)
    out, flipped = train_transform(torch.randn(3, 10, 128, 170), 112, rng)
    assert out.shape == (3, 10, 112, 112) and isinstance(flipped, bool)
    assert center_crop(x, 224).shape == (3, 10, 224, 224)
    tc = ten_crop(x, 224)
    assert tc.shape == (10, 3, 10, 224, 224)
    assert torch.allclose(tc[5], flip(tc[0]))  # mirrors follow the five crops


def test_test_stacks_interleave_and_clamp():
    class IndexFlow(torch.nn.Module):  # flow x = index of the first frame, y = minus it
        def forward(self, a, b):
            v = a[:, :1] * 255.0
            return {"flow": torch.cat([v, -v], 1)}

    frames = np.broadcast_to(np.arange(4, dtype=np.uint8)[:, None, None, None], (4, 8, 8, 3)).copy()
    st = eval_stacks(IndexFlow(), frames, snippets=2, length=5)  # 3 fields: snippets clamp at field 2
    assert st.shape == (2, 10, 8, 8)
    assert st[0, 0::2, 0, 0].tolist() == [0, 1, 2, 2, 2] and st[0, 1::2, 0, 0].tolist() == [0, -1, -2, -2, -2]
    assert stack_fields(torch.arange(3.0)[:, None, None, None].expand(3, 2, 1, 1), [[2, 0]]).shape == (1, 4, 1, 1)
    with pytest.raises(DataError):
        eval_stacks(IndexFlow(), frames[:1], snippets=2, length=5)


def test_camera_compensation_removes_an_affine_camera_and_keeps_the_person():
    from miburi.gesture.tsn.transforms import compensate_camera

    h, w = 48, 64
    yy, xx = torch.meshgrid(torch.arange(h).float(), torch.arange(w).float(), indexing="ij")
    cam = torch.stack([0.5 + 0.01 * xx - 0.003 * yy, -0.3 + 0.002 * xx + 0.004 * yy])  # shake: shift+rot+zoom
    x = cam.repeat(2, 5, 1, 1).clone()  # (2 snippets, 10 channels, H, W)
    x[:, 0::2, 10:30, 25:35] += 3.0  # the person moves right, over 6 % of the picture
    y = compensate_camera(x)
    assert y.shape == x.shape
    assert float(y[:, :, :8].abs().max()) < 1e-4  # background: no motion left
    assert torch.allclose(y[:, 0::2, 20, 30], torch.full((2, 5), 3.0), atol=1e-3)
    assert float(y[:, 1::2, 20, 30].abs().max()) < 1e-3
    assert torch.allclose(compensate_camera(torch.zeros(1, 4, 8, 8)), torch.zeros(1, 4, 8, 8))
    g = x.clone().requires_grad_(True)  # end-to-end: gradients pass the subtraction
    compensate_camera(g).sum().backward()
    assert torch.allclose(g.grad, torch.ones_like(g))


def test_test_transforms_compensate_the_camera_like_training():
    x = torch.full((3, 10, 120, 160), 1.5)  # a pure camera pan
    assert float(center_crop(x, 112).abs().max()) < 1e-3
    assert float(ten_crop(x, 112).abs().max()) < 1e-3
    out, _ = train_transform(x, 112, np.random.default_rng(0))
    assert float(out.abs().max()) < 1e-3


def test_train_crops_keep_a_centred_person():
    """TSN's corner crops at 0.66 scale cut parts of a standing, gesturing person (head at the
    top centre, hands out at 28 % / 72 % of the width) out of the picture; the default crops
    keep all of them in every draw."""
    x = torch.zeros(1, 10, 120, 160)
    x[:, 0, 14:24, 75:85] = 1.0  # head
    x[:, 2, 55:62, 43:47] = 1.0  # a hand pointing out to image left
    x[:, 4, 55:62, 113:117] = 1.0  # ... and to image right
    x[:, 6, 100:108, 72:88] = 1.0  # the bag by the feet

    def lost(rng, **kw) -> int:
        return sum(bool((multiscale_crop(x, 112, rng, **kw)[0, 0:8:2].flatten(1).sum(1) == 0).any())
                   for _ in range(300))

    assert lost(np.random.default_rng(0)) == 0
    assert lost(np.random.default_rng(0), scales=(1.0, 0.875, 0.75, 0.66), positions="tsn") > 30
    with pytest.raises(ValueError):
        multiscale_crop(x, 112, np.random.default_rng(0), positions="corners")


def test_models_from_before_camera_compensation_are_refused(tmp_path):
    import json

    from miburi.gesture.tsn.modeldir import read_card

    (tmp_path / "card.json").write_text(json.dumps({"format": "miburi-tsn/1", "classes": ["a", "b"]}))
    with pytest.raises(MiburiError, match="camera-motion compensation"):
        read_card(tmp_path)


def test_small_backbone_sees_a_small_blob_anywhere():
    """A hand's flow is a few-pixel blob. Strided 1x1 shortcuts (with zero-initialised residual
    branches) kept 1 pixel in 64 and gave no response for ~90 % of blob positions at init, so
    most training clips sent no gradient; the average-pooled shortcuts respond everywhere."""
    torch.manual_seed(0)
    net = SmallFlowNet(10).eval()
    zero = torch.zeros(1, 10, 64, 64)
    with torch.no_grad():
        f0 = net(zero)
        blobs = []
        for y in range(8, 56, 5):
            for x in range(8, 56, 5):
                b = zero.clone()
                b[:, :, y:y + 3, x:x + 3] = 6.0
                blobs.append(b)
        resp = (net(torch.cat(blobs)) - f0).abs().sum(dim=1)
    assert float(resp.min()) > 0.1 * float(resp.max())


def test_order_consensus_tells_a_motion_from_its_reverse_where_the_average_cannot():
    """pick-bag and drop-bag are near time-reverses: TSN's average is blind to the order of the
    snippets, a classifier per segment is not (and scores N test snippets by their position)."""
    import torch

    from miburi.gesture.tsn.model import TSN

    torch.manual_seed(0)
    x = torch.randn(1, 2, 10, 32, 32)
    rev = x.flip(1)
    avg = TSN(3, backbone="small", segments=2, consensus="avg").eval()
    assert torch.allclose(avg(x), avg(rev), atol=1e-6)
    order = TSN(3, backbone="small", segments=2, consensus="order").eval()
    torch.nn.init.normal_(order.fc.weight, 0, 1.0)
    assert order.fc.weight.shape == (2 * 3, order.base.out_features)
    assert not torch.allclose(order(x), order(rev), atol=1e-4)
    # 4 evenly spaced test snippets: the first two are scored by segment 0's classifier, the rest by 1's
    x4 = torch.randn(1, 4, 10, 32, 32)
    feats = order.base(x4[0])
    w, b = order.fc.weight.reshape(2, 3, -1), order.fc.bias.reshape(2, 3)
    want = torch.stack([feats[i] @ w[i * 2 // 4].T + b[i * 2 // 4] for i in range(4)])
    assert torch.allclose(order.snippet_scores(x4)[0], want, atol=1e-4)
    with pytest.raises(MiburiError, match="consensus"):
        TSN(3, backbone="small", consensus="max")
