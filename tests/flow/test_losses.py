"""The multi-scale EPE loss against a hand computation, and its use on real network outputs."""

import math

import pytest
import torch

from miburi.flow.losses import DIV_FLOW, SCALE_WEIGHTS, multiscale_loss, pixel_weights, pool_ground_truth
from miburi.flow.models import create_model


def hand_loss(preds, gt, valid, pad, weights, reduction="sum"):
    """Plain loops: pad, pool each k x k block valid-weighted, sum weighted EPEs."""
    left, right, top, bottom = pad
    b, _, h, w = gt.shape
    H, W = h + top + bottom, w + left + right
    G = torch.zeros(b, 2, H, W, dtype=torch.float64)
    V = torch.zeros(b, H, W, dtype=torch.float64)
    G[:, :, top:top + h, left:left + w] = gt.double() / 20
    V[:, top:top + h, left:left + w] = valid.double()
    total = 0.0
    for pred in preds:
        k = H // pred.shape[-2]
        term, nvalid = 0.0, 0.0
        for n in range(b):
            for y in range(pred.shape[-2]):
                for x in range(pred.shape[-1]):
                    vb = V[n, y * k:(y + 1) * k, x * k:(x + 1) * k]
                    frac = float(vb.mean())
                    if frac == 0:
                        continue
                    g = (G[n, :, y * k:(y + 1) * k, x * k:(x + 1) * k] * vb).sum((1, 2)) / vb.sum()
                    d = pred[n, :, y, x].double() / 20 - g
                    term += frac * math.sqrt(float((d ** 2).sum()))
                    nvalid += frac
        total += weights[k] * (term / b if reduction == "sum" else term / nvalid)
    return total


@pytest.mark.parametrize("reduction", ["sum", "mean"])
def test_matches_hand_computation_with_padding_and_invalid_pixels(reduction):
    g = torch.Generator().manual_seed(0)
    b, h, w = 2, 12, 14
    pad = (1, 1, 2, 2)  # the network padded 12x14 to 16x16
    gt = torch.randn(b, 2, h, w, generator=g) * 5
    valid = (torch.rand(b, h, w, generator=g) > 0.2).float()
    preds = [torch.randn(b, 2, 16 // k, 16 // k, generator=g) * 5 for k in (1, 2, 4, 8, 16)]
    out = {"flows": preds, "padding": pad}
    loss, logs = multiscale_loss(out, gt, valid, reduction=reduction)
    expect = hand_loss(preds, gt, valid, pad, SCALE_WEIGHTS, reduction)
    assert math.isclose(float(loss), expect, rel_tol=1e-5)
    assert set(logs) == {"epe_1/1", "epe_1/2", "epe_1/4", "epe_1/8", "epe_1/16"}


def test_caffe_weights_and_a_perfect_prediction_costs_nothing():
    assert [SCALE_WEIGHTS[k] for k in (4, 8, 16, 32, 64)] == [0.005, 0.01, 0.02, 0.08, 0.32]
    gt = torch.full((1, 2, 64, 64), 3.0)
    valid = torch.ones(1, 64, 64)
    preds = [gt[..., ::k, ::k].clone() for k in (4, 8, 16, 32, 64)]  # constant flow pools to itself
    loss, _ = multiscale_loss({"flows": preds, "padding": (0, 0, 0, 0)}, gt, valid)
    assert float(loss) == pytest.approx(0.0, abs=1e-6)
    # one pixel off by 20 px (= 1 in flow/20 units) at 1/64 costs exactly the 1/64 weight
    preds[-1][0, 0, 0, 0] += DIV_FLOW
    loss, _ = multiscale_loss({"flows": preds, "padding": (0, 0, 0, 0)}, gt, valid)
    assert float(loss) == pytest.approx(0.32, rel=1e-6)


def test_pooling_ignores_invalid_pixels():
    flow = torch.tensor([[[[1.0, 100.0], [3.0, 5.0]]]]).expand(1, 2, 2, 2)
    valid = torch.tensor([[[1.0, 0.0], [1.0, 1.0]]])
    pooled, frac = pool_ground_truth(flow, valid, 2)
    assert float(pooled[0, 0, 0, 0]) == pytest.approx(3.0)
    assert float(frac[0, 0, 0]) == pytest.approx(0.75)


@pytest.mark.parametrize("name, n", [("flownets", 5), ("attmidflownext32", 7)])
def test_runs_on_every_head_and_backpropagates(name, n):
    model = create_model(name, width=0.125)
    img = torch.rand(2, 3, 36, 60)
    out = model(img, img)
    assert len(out["flows"]) == n
    loss, logs = multiscale_loss(out, torch.zeros(2, 2, 36, 60), torch.ones(2, 36, 60))
    loss.backward()
    assert math.isfinite(float(loss.detach())) and len(logs) == n
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in model.parameters())


def test_unknown_scale_is_an_error():
    out = {"flows": [torch.zeros(1, 2, 1, 1)], "padding": (0, 0, 0, 0)}
    with pytest.raises(ValueError, match="1/128"):
        multiscale_loss(out, torch.zeros(1, 2, 128, 128), torch.ones(1, 128, 128))


def test_motion_weight_scales_each_pixel_by_one_plus_its_true_motion():
    # two pixels, both predicted 1 px off: one still, one moving 4 px; 1/1 only, weights 1
    gt = torch.zeros(1, 2, 1, 2)
    gt[0, 0, 0, 1] = 4.0
    pred = gt.clone()
    pred[0, 1] += 1.0  # every pixel 1 px off in y
    out = {"flows": [pred], "padding": (0, 0, 0, 0)}
    valid = torch.ones(1, 1, 2)
    plain, logs = multiscale_loss(out, gt, valid, weights={1: 1.0})
    weighted, logs_w = multiscale_loss(out, gt, valid, weights={1: 1.0}, loss_weight="motion")
    assert float(plain) == pytest.approx(2 / DIV_FLOW)
    assert float(weighted) == pytest.approx((1 + 5) / DIV_FLOW)  # still pixel x1, moving one x(1 + 4)
    assert float(logs_w["epe_1/1"]) == pytest.approx(float(logs["epe_1/1"]))  # logged EPE stays the plain one


def test_motion_pair_weight_moves_loss_to_moving_pixels_inside_each_pair():
    # pair 0: one still pixel, one moving 4 px; pair 1: both moving 20 px (a Chairs pair), capped alike
    gt = torch.zeros(2, 2, 1, 2)
    gt[0, 0, 0, 1] = 4.0
    gt[1, 0] = 20.0
    valid = torch.ones(2, 1, 2)
    w = pixel_weights(gt, valid, "motion-pair")
    assert torch.allclose(w.sum((1, 2)), torch.tensor([2.0, 2.0]))  # each pair keeps its share
    assert float(w[0, 0, 1]) == pytest.approx(2 * 5 / 6)  # (1 + 4) / mean(1, 5)
    assert torch.allclose(w[1], torch.ones(1, 2))  # uniform motion: uniform weight, however fast
    gt[1, 0, 0, 0] = 100.0  # beyond the cap: still the same weight as 20 px
    assert torch.allclose(pixel_weights(gt, valid, "motion-pair")[1], torch.ones(1, 2))
    with pytest.raises(ValueError, match="loss weight"):
        pixel_weights(gt, valid, "speed")
