"""FlowNetS's fine stages (--fine): predictions at 1/2 and 1/1 that correct the upsampled flow,
starting at zero correction so weights without them load and train on."""

import json

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from miburi.cli.main import main
from miburi.errors import MiburiError
from miburi.flow.losses import multiscale_loss
from miburi.flow.methods import load_method
from miburi.flow.models import create_model
from miburi.flow.runtime import prepare
from miburi.flow.weights import save_weights

pytestmark = pytest.mark.usefixtures("one_thread")


def pair(h=72, w=100):
    g = torch.Generator().manual_seed(0)
    img1 = torch.rand(1, 3, h, w, generator=g)
    return img1, torch.roll(img1, shifts=(1, 2), dims=(-2, -1))


def up(flow, like):
    return F.interpolate(flow, size=like.shape[-2:], mode="bilinear", align_corners=False)


@pytest.mark.parametrize("fine", [1, 2])
def test_fine_stages_predict_at_half_and_full_resolution_and_start_as_bilinear_upsampling(fine):
    torch.manual_seed(0)
    net = create_model("flownets", width=0.125, fine=fine).eval()
    img1, img2 = pair()  # padded to 128x128
    with torch.inference_mode():
        out = net(img1, img2)
    flows = out["flows"]
    assert len(flows) == 5 + fine and flows[0].shape[-2:] == (128 // 2 ** (2 - fine),) * 2
    assert flows[fine].shape[-2:] == (32, 32)  # FlowNetS's own 1/4 prediction, unchanged below them
    # zero correction at start: each fine stage is the coarser flow upsampled bilinearly by 2
    for k in range(fine):
        torch.testing.assert_close(flows[k], up(flows[k + 1] / 20, flows[k]) * 20)
    loss, logs = multiscale_loss(out, torch.zeros(1, 2, 72, 100), torch.ones(1, 72, 100))
    assert torch.isfinite(loss) and f"epe_1/{2 ** (2 - fine)}" in logs


def test_a_nonzero_correction_changes_the_upsampled_field():
    torch.manual_seed(0)
    net = create_model("flownets", width=0.125, fine=2).eval()
    with torch.no_grad():
        for stage in net.head.fine:
            stage.correct.weight.normal_(0, 0.05)
    img1, img2 = pair()
    with torch.inference_mode():
        flows = net(img1, img2)["flows"]
    assert (flows[0] - up(flows[1], flows[0])).abs().mean() > 1e-3


def test_fine_stages_are_refused_on_heads_that_already_reach_full_resolution_and_beyond_two():
    with pytest.raises(MiburiError, match="base head.*already predicts at full resolution"):
        create_model("attflownext32", width=0.125, fine=1)
    with pytest.raises(MiburiError, match="fine must be 0, 1"):
        create_model("flownets", width=0.125, fine=3)



def test_weights_without_fine_stages_start_a_fine_run_whose_card_rebuilds_it(tiny_chairs, tmp_path, capsys):
    torch.manual_seed(1)
    plain = create_model("flownets", width=0.125, prior="dis-fast", prior_scale=2)
    start = tmp_path / "plain.safetensors"
    save_weights(plain, start, {"model": "flownets", "width": 0.125, "arch": {"prior": "dis-fast", "prior_scale": 2}})
    out = tmp_path / "run"
    common = ["--dataset", f"chairs:{tiny_chairs}:train", "--batch", "2", "--crop", "64x96", "--augment", "none",
              "--workers", "0", "--threads", "1", "--lr", "1e-12"]
    assert main(["flow", "train", "--out", str(out), "--quiet", "--init", str(start), "--prior", "dis-fast",
                 "--prior-scale", "2", "--fine", "2", "--steps", "1", *common]) == 0
    card = json.loads((out / "model.json").read_text())
    assert card["arch"] == {"prior": "dis-fast", "prior_scale": 2, "fine": 2}
    assert "--prior-scale 2 from" not in capsys.readouterr().err  # given, not taken from the card
    again = tmp_path / "again"  # the scale left out: the card's, and the command says so
    assert main(["flow", "train", "--out", str(again), "--quiet", "--init", str(start), "--prior", "dis-fast",
                 "--steps", "1", *common]) == 0
    assert f"--prior-scale 2 from {start}'s card" in capsys.readouterr().err
    assert json.loads((again / "model.json").read_text())["arch"] == {"prior": "dis-fast", "prior_scale": 2}
    net = load_method(weights=str(out / "model.safetensors"))
    for stage in net.head.fine:  # a step at lr 1e-12 leaves the zero correction they started from near zero
        assert stage.correct.weight.abs().max() < 1e-6
    theirs = plain.state_dict()
    for key, value in net.state_dict().items():
        if key in theirs and value.is_floating_point() and "running" not in key:
            torch.testing.assert_close(value, theirs[key], atol=1e-6, rtol=0)
    assert main(["flow", "train", "--out", str(out), "--resume", "--fine", "1"]) == 2  # fixed on resume
    assert "fine" in capsys.readouterr().err


@pytest.mark.parametrize("backend", ["eager", "onnxruntime"])
def test_prepared_paths_match_the_module_with_fine_stages(tmp_path, backend):
    torch.manual_seed(2)
    net = create_model("flownets", width=0.125, fine=2)
    with torch.no_grad():
        for stage in net.head.fine:
            stage.correct.weight.normal_(0, 0.05)
    weights = tmp_path / "net.safetensors"
    save_weights(net, weights, {"model": "flownets", "width": 0.125, "arch": {"fine": 2}})
    method = load_method(weights=str(weights))
    img1, img2 = pair()
    with torch.inference_mode():
        ref = method(img1, img2)["flow"]
    got = prepare(method, precision="fp32", backend=backend)(img1, img2)["flow"]
    torch.testing.assert_close(got, ref, atol=1e-4, rtol=1e-4)
    assert np.isfinite(got.numpy()).all() and ref.abs().mean() > 0
