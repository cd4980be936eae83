"""The model zoo: every network honours the one contract at awkward sizes."""

import pytest
import torch

from miburi.errors import MiburiError
from miburi.flow.models import create_model, list_models, model_info
from miburi.flow.models.correlation import Correlation
from miburi.flow.profile import count_flops, count_params

PAPER_17 = [
    "flownets", "flownetres", "flownetinc", "flownext32", "flownext64",
    *[f"{h}flow{b}" for h in ("att", "mid", "attmid") for b in ("netres", "netinc", "next32", "next64")],
]  # fmt: skip


def test_registry_has_the_17_networks_and_the_two_baselines():
    names = list_models()
    assert set(PAPER_17) <= set(names) and len(set(PAPER_17)) == 17
    assert {"flownetc", "spynet"} <= set(names)


@pytest.mark.parametrize("name", list_models())
def test_forward_backward_at_odd_size(name):
    torch.manual_seed(0)
    model = create_model(name, width=0.25)
    img1, img2 = torch.rand(2, 3, 75, 100), torch.rand(2, 3, 75, 100)
    out = model(img1, img2)
    assert out["flow"].shape == (2, 2, 75, 100)
    assert torch.isfinite(out["flow"]).all()
    assert len(out["flows"]) >= 5
    sizes = [f.shape[-1] for f in out["flows"]]
    assert sizes == sorted(sizes, reverse=True), "flows must be finest first"
    loss = sum(f.abs().mean() for f in out["flows"])
    loss.backward()
    grads = [p.grad for p in model.parameters() if p.requires_grad]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)
    assert any(g.abs().sum() > 0 for g in grads)


def test_full_resolution_heads_predict_at_input_scale():
    out = create_model("attmidflownext32", width=0.25)(torch.rand(1, 3, 64, 128), torch.rand(1, 3, 64, 128))
    assert out["flows"][0].shape[-2:] == (64, 128)
    assert out["flows"][-1].shape[-2:] == (1, 2)  # 1/64


def test_flownets_parameter_count_is_the_reference():
    # FlowNetPytorch's FlowNetS without BN: biased convs, bias-free deconvs and flow predictors.
    assert count_params(create_model("flownets")) == 38_675_536


def test_baseline_parameter_counts_match_the_published_sizes():
    assert abs(count_params(create_model("flownetc")) - 39.17e6) < 0.05e6
    assert abs(count_params(create_model("spynet")) - 1.2e6) < 0.01e6


def test_flownets_flops_at_384x512():
    assert abs(count_flops(create_model("flownets"), height=384, width=512) / 1e9 - 31.6) < 0.02 * 31.6


def test_width_scales_channels():
    assert count_params(create_model("flownets", width=0.5)) < count_params(create_model("flownets")) / 3


def test_bad_names_and_widths_are_clear_errors():
    with pytest.raises(MiburiError, match="unknown flow model 'flownetz'"):
        create_model("flownetz")
    for w in (0, -1.0):
        with pytest.raises(MiburiError, match="width"):
            create_model("flownets", width=w)
    assert model_info("FlowNetS").paper_params == 38.5e6


def test_shape_errors_are_value_errors():
    model = create_model("flownets", width=0.25)
    with pytest.raises(ValueError, match="differ in shape"):
        model(torch.rand(1, 3, 64, 64), torch.rand(1, 3, 64, 96))
    with pytest.raises(ValueError, match="at least 32x32"):
        model(torch.rand(1, 3, 16, 64), torch.rand(1, 3, 16, 64))
    with pytest.raises(ValueError, match=r"\(B,3,H,W\)"):
        model(torch.rand(1, 1, 64, 64), torch.rand(1, 1, 64, 64))


def test_minimum_size_32_works():
    model = create_model("midflownetinc", width=0.25).eval()  # BN cannot train on one 1x1 sample
    with torch.no_grad():
        out = model(torch.rand(1, 3, 32, 33), torch.rand(1, 3, 32, 33))
    assert out["flow"].shape == (1, 2, 32, 33)


def test_correlation_equals_naive_loop():
    torch.manual_seed(1)
    f1, f2 = torch.randn(2, 5, 7, 9), torch.randn(2, 5, 7, 9)
    corr = Correlation(max_displacement=4, stride=2)
    out = corr(f1, f2)
    offsets = range(-4, 5, 2)
    assert out.shape == (2, 25, 7, 9)
    naive = torch.zeros_like(out)
    for b in range(2):
        k = 0
        for dy in offsets:
            for dx in offsets:
                for y in range(7):
                    for x in range(9):
                        yy, xx = y + dy, x + dx
                        if 0 <= yy < 7 and 0 <= xx < 9:
                            naive[b, k, y, x] = (f1[b, :, y, x] * f2[b, :, yy, xx]).sum() / 5
                k += 1
    torch.testing.assert_close(out, naive)


def test_flownetc_correlation_has_441_channels():
    assert Correlation(max_displacement=20, stride=2).out_channels == 441


def test_spynet_with_zero_residual_is_zero_flow():
    model = create_model("spynet", width=0.25)
    for p in model.parameters():
        torch.nn.init.zeros_(p)
    out = model(torch.rand(1, 3, 48, 40), torch.rand(1, 3, 48, 40))
    assert out["flow"].abs().max() == 0
