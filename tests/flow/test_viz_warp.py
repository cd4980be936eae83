"""Colour wheel properties and warp exactness (integer shifts bit-exact, subpixel by hand)."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from miburi.flow import io
from miburi.flow.viz import flow_grid, flow_to_color, make_colorwheel, save_flow_png
from miburi.flow.warp import backward_warp, warp_numpy


# ---------------------------------------------------------------- colour wheel
def test_colorwheel_segments():
    wheel = make_colorwheel()
    assert wheel.shape == (55, 3) and wheel.min() >= 0 and wheel.max() <= 255
    # segment starts RY15 YG6 GC4 CB11 BM13 MR6: red, yellow, green, cyan, blue, magenta
    for i, rgb in [(0, (255, 0, 0)), (15, (255, 255, 0)), (21, (0, 255, 0)),
                   (25, (0, 255, 255)), (36, (0, 0, 255)), (49, (255, 0, 255))]:
        assert tuple(wheel[i]) == rgb


def _colour_of(u, v, **kw):
    flow = np.zeros((1, 2, 2), np.float32)
    flow[0, 0] = [u, v]
    flow[0, 1] = [1e-3, 0]  # near-zero companion so max magnitude is |(u, v)|
    return flow_to_color(flow, **kw)[0, 0].astype(int)


def test_zero_flow_white_and_unknown_black():
    col = flow_to_color(np.zeros((3, 4, 2), np.float32))
    assert col.dtype == np.uint8 and col.shape == (3, 4, 3) and (col == 255).all()
    flow = np.ones((2, 3, 2), np.float32)
    flow[0, 0] = [np.nan, 0]
    flow[0, 1] = [1e10, 0]
    flow[0, 2] = [0, -np.inf]
    col = flow_to_color(flow)
    assert (col[0] == 0).all()
    assert (col[1] > 0).any(axis=1).all()  # huge values did not set the scale to ~0
    assert (flow_to_color(np.full((2, 2, 2), np.nan)) == 0).all()


def test_direction_to_hue():
    r, g, b = _colour_of(1, 0)  # right: red
    assert r == 255 and g < 40 and b < 40
    r, g, b = _colour_of(-1, 0)  # left: cyan/blue
    assert r < 40 and g > 150 and b > 150
    r, g, b = _colour_of(0, 1)  # down (image y): orange-yellow
    assert r == 255 and g > 150 and b < 40
    r, g, b = _colour_of(0, -1)  # up: blue-violet
    assert b == 255 and r < 128 and g < 40
    # continuity: a small rotation changes the colour a little
    a, c = _colour_of(np.cos(0.5), np.sin(0.5)), _colour_of(np.cos(0.52), np.sin(0.52))
    assert np.abs(a - c).max() < 20


def test_magnitude_and_max_flow():
    half = _colour_of(1, 0, max_flow=2.0)
    full = _colour_of(2, 0, max_flow=2.0)
    over = _colour_of(4, 0, max_flow=2.0)
    assert half.min() > full.min()  # less saturated, closer to white
    assert (over <= full).all() and over[0] < full[0]  # beyond max_flow: same hue, dimmed
    with pytest.raises(ValueError, match="max_flow"):
        flow_to_color(np.zeros((2, 2, 2)), max_flow=0)
    with pytest.raises(ValueError, match=r"\(2, 2, 3\)"):
        flow_to_color(np.zeros((2, 2, 3)))


def test_save_and_grid(tmp_path):
    flow = np.random.default_rng(0).standard_normal((6, 8, 2)).astype(np.float32)
    save_flow_png(tmp_path / "f.png", flow, max_flow=3.0)
    np.testing.assert_array_equal(io.read_image(tmp_path / "f.png"), flow_to_color(flow, max_flow=3.0))
    img = np.zeros((6, 8, 3), np.uint8)
    grid = flow_grid([img, img], [flow, 2 * flow])
    assert grid.shape == (12, 16, 3) and grid.dtype == np.uint8
    np.testing.assert_array_equal(grid[6:, 8:], flow_to_color(2 * flow))  # shared scale


# ---------------------------------------------------------------- warp
def _shifted(img, dx, dy):
    """out[y, x] = img[y + dy, x + dx], zero outside: what warping by constant (dx, dy) gives."""
    out = torch.zeros_like(img)
    h, w = img.shape[-2:]
    out[..., max(0, -dy):h - max(0, dy), max(0, -dx):w - max(0, dx)] = \
        img[..., max(0, dy):h + min(0, dy), max(0, dx):w + min(0, dx)]
    return out


@pytest.mark.parametrize("h, w", [(97, 131), (436, 1024), (1, 9), (8, 1)])
def test_integer_shift_is_bit_exact(h, w):
    torch.manual_seed(0)
    img = torch.rand(2, 3, h, w)
    shifts = [(3 if w > 3 else 0, -2 if h > 2 else 0), (-1 if w > 1 else 0, 1 if h > 1 else 0)]
    flow = torch.zeros(2, 2, h, w)
    for i, (dx, dy) in enumerate(shifts):
        flow[i, 0], flow[i, 1] = dx, dy
    out, valid = backward_warp(img, flow)
    assert valid.dtype == torch.bool and valid.shape == (2, 1, h, w)
    for i, (dx, dy) in enumerate(shifts):
        assert torch.equal(out[i], _shifted(img[i], dx, dy))
        ones = _shifted(torch.ones(1, h, w), dx, dy).bool()
        assert torch.equal(valid[i], ones)


def test_subpixel_against_hand_computation():
    img = torch.tensor([[0.0, 1, 2], [3, 4, 5]]).view(1, 1, 2, 3)
    flow = torch.zeros(1, 2, 2, 3)
    flow[0, :, 0, 0] = torch.tensor([0.25, 0.5])  # sample (x=0.25, y=0.5)
    flow[0, :, 1, 2] = torch.tensor([0.5, 0.0])  # sample (x=2.5, y=1): half outside
    flow[0, :, 0, 1] = torch.tensor([float("nan"), 0.0])
    out, valid = backward_warp(img, flow)
    # 0.75*0.5*0 + 0.25*0.5*1 + 0.75*0.5*3 + 0.25*0.5*4
    assert out[0, 0, 0, 0].item() == pytest.approx(1.75, abs=1e-6)
    assert out[0, 0, 1, 2].item() == pytest.approx(0.5 * 5, abs=1e-6)  # blends with zero
    assert out[0, 0, 0, 1].item() == 0 and not valid[0, 0, 0, 1]
    assert valid[0, 0].tolist() == [[True, False, True], [True, True, False]]


@pytest.mark.parametrize("exact", [True, False])
def test_matches_grid_sample_convention(exact):
    torch.manual_seed(1)
    img, flow = torch.rand(2, 3, 17, 23), torch.randn(2, 2, 17, 23) * 4
    ys, xs = torch.meshgrid(torch.arange(17.0), torch.arange(23.0), indexing="ij")
    grid = torch.stack([(xs + flow[:, 0]) * 2 / 22 - 1, (ys + flow[:, 1]) * 2 / 16 - 1], -1)
    ref = F.grid_sample(img, grid, align_corners=True, padding_mode="zeros")
    out, _ = backward_warp(img, flow, exact=exact)
    assert (out - ref).abs().max() < 1e-5


def test_gradients():
    torch.manual_seed(2)
    img = torch.rand(1, 2, 5, 6, dtype=torch.float64, requires_grad=True)
    flow = (torch.rand(1, 2, 5, 6, dtype=torch.float64) * 3 - 1.5 + 0.13).requires_grad_()
    assert torch.autograd.gradcheck(lambda i, f: backward_warp(i, f)[0], (img, flow))


def test_warp_numpy_and_shapes():
    rng = np.random.default_rng(0)
    img = rng.random((6, 7, 3)).astype(np.float32)
    flow = np.zeros((6, 7, 2), np.float32)
    flow[..., 0] = 1
    out, valid = warp_numpy(img, flow)
    np.testing.assert_array_equal(out[:, :-1], img[:, 1:])
    assert out.dtype == np.float32 and valid.shape == (6, 7) and not valid[:, -1].any()
    grey, _ = warp_numpy(img[..., 0], flow)
    np.testing.assert_array_equal(grey, out[..., 0])
    with pytest.raises(ValueError, match=r"\(6, 7, 3\)"):
        warp_numpy(img, flow[:5])
    with pytest.raises(ValueError, match="floating"):
        backward_warp(torch.zeros(1, 3, 4, 4, dtype=torch.uint8), torch.zeros(1, 2, 4, 4))
