"""A FlowNet that refines a classical prior: the residual at every scale, training from plain
weights, the card, and every runtime path running OpenCV's stage beside the network."""

import json

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from miburi.cli.main import main
from miburi.errors import MiburiError
from miburi.flow.classical import create_classical
from miburi.flow.losses import SCALE_WEIGHTS, multiscale_loss
from miburi.flow.methods import load_method
from miburi.flow.models import create_model
from miburi.flow.models.prior import EXTRA_CHANNELS, widen_input
from miburi.flow.runtime import prepare
from miburi.flow.warp import backward_warp
from miburi.flow.weights import save_weights

pytestmark = pytest.mark.usefixtures("one_thread")


def textured_pair(h=72, w=100, shift=(3, 2)):
    """A smooth random texture and the same texture moved by (dx, dy) px: DIS finds real motion."""
    g = torch.Generator().manual_seed(0)
    base = F.interpolate(torch.rand(1, 3, h // 4 + 4, w // 4 + 4, generator=g), size=(h + 16, w + 16), mode="bicubic",
                         align_corners=False).clamp(0, 1)
    dx, dy = shift
    return base[..., 8:8 + h, 8:8 + w].contiguous(), base[..., 8 - dy:8 - dy + h, 8 - dx:8 - dx + w].contiguous()


def prior_inputs(img1, img2):
    """What the refining network reads, computed here from the classical method itself."""
    prior = create_classical("dis-fast")(img1, img2)["flow"]
    warped = backward_warp(img2, prior, exact=False)[0]
    extra = torch.cat([prior / 20.0, (img1 - warped).abs().mean(dim=1, keepdim=True)], dim=1)
    return prior, warped, extra


def test_the_network_reads_the_prior_and_adds_its_residual_at_every_scale():
    torch.manual_seed(0)
    net = create_model("flownets", width=0.125, prior="dis-fast").eval()
    img1, img2 = textured_pair()  # 72x100: padded to 128x128, so the scales are pooled in the padded frame
    with torch.inference_mode():
        out = net(img1, img2)
        prior, warped, extra = prior_inputs(img1, img2)
        assert prior.abs().mean() > 1.0  # the prior did find the motion
        residual = net.network(img1, warped, extra)
    torch.testing.assert_close(out["prior"], prior)
    torch.testing.assert_close(out["flow"], residual["flow"] + prior)
    left, right, top, bottom = residual["padding"]
    padded = F.pad(prior, (left, right, top, bottom), mode="replicate")
    assert len(out["flows"]) == len(residual["flows"]) + 1 == 6
    for total, res in zip(out["flows"][1:], residual["flows"]):
        factor = padded.shape[-2] // res.shape[-2]
        torch.testing.assert_close(total, res + F.avg_pool2d(padded, factor))
    # the loss also sees the full-resolution sum, the output that is evaluated, in the padded frame
    up = F.interpolate(residual["flows"][0], size=padded.shape[-2:], mode="bilinear", align_corners=False)
    torch.testing.assert_close(out["flows"][0], padded + up)
    torch.testing.assert_close(out["flows"][0][..., top:top + 72, left:left + 100], out["flow"])
    assert out["scale_weights"][1] == SCALE_WEIGHTS[1]


def test_at_prior_scale_2_the_network_refines_at_half_resolution_with_its_own_loss_weights():
    torch.manual_seed(5)
    net = create_model("flownets", width=0.125, prior="dis-fast", prior_scale=2).eval()
    img1, img2 = textured_pair()  # 72x100: the network sees 36x50, padded to 64x64
    half = lambda t: F.avg_pool2d(t, 2)  # noqa: E731 - bilinear halving is the 2x2 mean
    with torch.inference_mode():
        out = net(img1, img2)
        prior, warped, extra = prior_inputs(img1, img2)
        small_extra = torch.cat([half(extra)[:, :2] / 2, half(extra)[:, 2:]], dim=1)
        small = net.network(half(img1), half(warped), small_extra)
    up = F.interpolate(small["flow"], size=(72, 100), mode="bilinear", align_corners=False) * 2
    torch.testing.assert_close(out["flow"], prior + up, atol=1e-5, rtol=1e-5)
    assert out["padding"] == tuple(2 * p for p in small["padding"])
    assert out["scale_weights"] == {1: SCALE_WEIGHTS[1], **{2 * k: w for k, w in SCALE_WEIGHTS.items()}}
    gt, valid = torch.zeros(1, 2, 72, 100), torch.ones(1, 72, 100)
    loss, logs = multiscale_loss(out, gt, valid)  # the 1/4 of a 36x50 input is 1/8 of the pair
    assert sorted(logs) == ["epe_1/1", "epe_1/128", "epe_1/16", "epe_1/32", "epe_1/64", "epe_1/8"]
    assert torch.isfinite(loss)
    with pytest.raises(ValueError, match="divisible by 2"):
        net(img1[..., :71, :], img2[..., :71, :])


def test_a_plain_networks_widened_weights_start_as_the_plain_network_on_the_warped_pair():
    torch.manual_seed(4)
    plain = create_model("flownets", width=0.125).eval()
    refining = create_model("flownets", width=0.125, prior="dis-fast").eval()
    refining.load_state_dict(widen_input(plain.state_dict(), refining))
    img1, img2 = textured_pair()
    with torch.inference_mode():
        prior, warped, _ = prior_inputs(img1, img2)
        expected = plain(img1, warped)["flow"] + prior
        torch.testing.assert_close(refining(img1, img2)["flow"], expected)
    assert widen_input(plain.state_dict(), plain).keys() == plain.state_dict().keys()


def test_a_prior_adds_only_its_input_channels_and_an_unknown_one_is_refused():
    plain, refining = create_model("flownets", width=0.125), create_model("flownets", width=0.125, prior="dis-fast")
    assert refining.state_dict().keys() == plain.state_dict().keys()
    changed = [k for k, v in refining.state_dict().items() if v.shape != plain.state_dict()[k].shape]
    assert changed == ["encoder.conv1.0.weight"] and refining.state_dict()[changed[0]].shape[1] == 6 + EXTRA_CHANNELS
    assert refining.arch == {"prior": "dis-fast"} and plain.arch == {}
    with pytest.raises(MiburiError, match="unknown flow prior 'sobel'"):
        create_model("flownets", width=0.125, prior="sobel")
    with pytest.raises(MiburiError, match="needs a prior"):
        create_model("flownets", width=0.125, prior_scale=2)
    with pytest.raises(MiburiError, match="positive integer"):
        create_model("flownets", width=0.125, prior="dis-fast", prior_scale=0)



def test_a_plain_networks_weights_start_a_refining_run_whose_card_rebuilds_it(tiny_chairs, tmp_path, capsys):
    torch.manual_seed(1)
    plain = tmp_path / "plain.safetensors"
    save_weights(create_model("flownets", width=0.125), plain, {"model": "flownets", "width": 0.125})
    out = tmp_path / "run"
    assert main(["flow", "train", "--out", str(out), "--quiet", "--init", str(plain), "--prior", "dis-fast", "--prior-scale", "2",
                 "--dataset", f"chairs:{tiny_chairs}:train", "--val", f"chairs:{tiny_chairs}:test", "--steps", "3",
                 "--batch", "2", "--crop", "64x96", "--augment", "none", "--workers", "0", "--threads", "1"]) == 0
    card = json.loads((out / "model.json").read_text())
    assert card["arch"] == {"prior": "dis-fast", "prior_scale": 2} and card["steps"] == 3 and np.isfinite(card["epe"])
    net = load_method(weights=str(out / "model.safetensors"))
    assert net.prior is not None and net.prior.name == "dis-fast" and net.prior_scale == 2
    assert main(["flow", "train", "--out", str(out), "--resume", "--prior", "dis-medium"]) == 2  # fixed on resume
    assert "prior" in capsys.readouterr().err


@pytest.mark.parametrize("backend", ["eager", "onnxruntime"])
@pytest.mark.parametrize(("pool", "scale"), [(1, 1), (2, 1), (1, 2)])
def test_prepared_paths_run_the_prior_in_opencv_beside_the_network(tmp_path, backend, pool, scale):
    torch.manual_seed(2)
    weights = tmp_path / "net.safetensors"
    arch = {"prior": "dis-fast", **({"prior_scale": scale} if scale > 1 else {})}
    save_weights(create_model("flownets", width=0.125, **arch), weights, {"model": "flownets", "width": 0.125, "arch": arch})
    method = load_method(weights=str(weights), pool=pool)
    img1, img2 = textured_pair()
    with torch.inference_mode():
        ref = method(img1, img2)["flow"]
    fast = prepare(method, precision="fp32", backend=backend)
    assert fast.info["prior"] == "dis-fast"
    got = fast(img1, img2)["flow"]
    assert got.shape == ref.shape == (1, 2, 72 // pool, 100 // pool)
    torch.testing.assert_close(got, ref, atol=1e-4, rtol=1e-4)
    assert ref.abs().mean() > 0.5  # the prior's motion is in the answer, not just the residual


def test_onnx_export_of_a_refining_network_is_its_residual_network(tmp_path, capsys):
    torch.manual_seed(3)
    weights = tmp_path / "net.safetensors"
    net = create_model("flownets", width=0.125, prior="dis-fast").eval()
    save_weights(net, weights, {"model": "flownets", "width": 0.125, "arch": {"prior": "dis-fast"}})
    out = tmp_path / "net.onnx"
    assert main(["export", "onnx", "--weights", str(weights), "--size", "100x72", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "inputs img1,warped,prior" in printed and "refines dis-fast" in printed
    from miburi.flow.onnx_export import run_session, session

    img1, img2 = textured_pair()
    with torch.inference_mode():
        prior, warped, extra = prior_inputs(img1, img2)
        whole = net(img1, img2)["flow"]
    residual = run_session(session(out), img1, warped, extra)
    torch.testing.assert_close(residual + prior, whole, atol=1e-4, rtol=1e-4)
    with pytest.raises(ValueError, match="takes 3 inputs"):
        run_session(session(out), img1, img2)
