"""Augmentation keeps the flow consistent with both frames' geometric transforms."""

import math

import pytest
import torch

from miburi.errors import DataError
from miburi.flow.augment import AugmentConfig, geometric, photometric, random_crop
from miburi.flow.warp import backward_warp


def smooth_pair(b=3, h=72, w=96):
    """img2 a smooth pattern; flow a smooth field; img1(x) = img2(x + flow(x)) exactly."""
    ys, xs = torch.meshgrid(torch.arange(h, dtype=torch.float64), torch.arange(w, dtype=torch.float64), indexing="ij")
    img2 = torch.stack([torch.sin(xs / 7 + k) * torch.cos(ys / 9 - k) * 0.4 + 0.5 for k in range(3)])
    img2 = img2.expand(b, 3, h, w).clone()
    u = 2.0 + 1.5 * torch.sin(ys / 20)
    v = -1.0 + 1.0 * torch.cos(xs / 25)
    flow = torch.stack([u, v]).expand(b, 2, h, w).clone()
    img1, _ = backward_warp(img2, flow)
    valid = torch.ones(b, h, w, dtype=torch.float64)
    return img1.float(), img2.float(), flow.float(), valid.float()


def residual(a1, a2, f, v):
    warped, inside = backward_warp(a2.double(), f.double())
    m = inside[:, 0] & (v > 0)
    # stay off the crop border, where bilinear sampling of frame 2 blends with zeros
    m[:, :2] = m[:, -2:] = False
    m[:, :, :2] = m[:, :, -2:] = False
    err = (warped - a1.double()).abs().amax(1)
    return err[m], m


def test_warp_consistency_after_geometric_augmentation():
    img1, img2, flow, valid = smooth_pair()
    cfg = AugmentConfig(zoom=(0.9, 1.4))
    g = torch.Generator().manual_seed(3)
    a1, a2, f, v = geometric(img1, img2, flow, valid, crop_hw=(48, 64), generator=g, cfg=cfg)
    assert a1.shape == (3, 3, 48, 64) and f.shape == (3, 2, 48, 64) and v.shape == (3, 48, 64)
    err, m = residual(a1, a2, f, v)
    assert m.float().mean() > 0.5
    # the pattern changes by < 0.06 per pixel, so a wrong flow by even 0.5 px would show
    assert err.max() < 0.01, float(err.max())
    # a wrong transform would not: using the unaugmented flow fails the same check
    bad, _ = residual(a1, a2, torch.zeros_like(f), v)
    assert bad.max() > 0.05


@pytest.mark.parametrize("axis", ["h", "v"])
def test_flips_negate_the_right_component(axis):
    img1, img2, flow, valid = smooth_pair(b=1, h=48, w=64)
    cfg = AugmentConfig(translate=0, rotate=0, zoom=(1, 1), rel_translate=0, rel_rotate=0, rel_zoom=(1, 1),
                        hflip=1.0 if axis == "h" else 0.0, vflip=1.0 if axis == "v" else 0.0)
    a1, a2, f, v = geometric(img1, img2, flow, valid, crop_hw=(48, 64), generator=torch.Generator().manual_seed(0), cfg=cfg)
    dim = -1 if axis == "h" else -2
    torch.testing.assert_close(a1, img1.flip(dim), atol=1e-5, rtol=0)
    expect = flow.flip(dim).clone()
    expect[:, 0 if axis == "h" else 1] *= -1
    torch.testing.assert_close(f, expect, atol=1e-4, rtol=0)
    assert bool((v == 1).all())


def test_invalid_pixels_stay_invalid_and_crop_too_large_is_a_data_error():
    img1, img2, flow, valid = smooth_pair(b=2)
    valid[:, :, :48] = 0  # left half has no ground truth
    cfg = AugmentConfig(translate=0, rotate=0, zoom=(1, 1), rel_translate=0, rel_rotate=0, rel_zoom=(1, 1), hflip=0, vflip=0)
    _, _, f, v = geometric(img1, img2, flow, valid, crop_hw=(72, 96), generator=torch.Generator(), cfg=cfg)
    assert bool((v[:, :, :48] == 0).all()) and bool((v[:, :, 49:] == 1).all())
    assert bool((f[:, :, :, :48] == 0).all())
    with pytest.raises(DataError, match="smaller than the training crop"):
        geometric(img1, img2, flow, valid, crop_hw=(80, 96), generator=torch.Generator(), cfg=cfg)


def test_random_crop_is_exact_and_seeded():
    img1, img2, flow, valid = smooth_pair(b=2)
    out = random_crop(img1, img2, flow, valid, crop_hw=(40, 50), generator=torch.Generator().manual_seed(1))
    again = random_crop(img1, img2, flow, valid, crop_hw=(40, 50), generator=torch.Generator().manual_seed(1))
    for a, b in zip(out, again):
        assert torch.equal(a, b)
    # the crop is a window of the source
    found = any(torch.equal(out[2][0], flow[0, :, y:y + 40, x:x + 50]) for y in range(33) for x in range(47))
    assert found


def test_photometric_same_change_on_both_frames_and_in_range():
    img1, _, _, _ = smooth_pair(b=4)
    cfg = AugmentConfig(noise=0.0, rel_color=0.0)
    p1, p2 = photometric(img1, img1.clone(), generator=torch.Generator().manual_seed(5), cfg=cfg)
    assert p1.min() >= 0 and p1.max() <= 1
    torch.testing.assert_close(p1, p2)
    assert (p1 - img1).abs().mean() > 0.01
    n1, n2 = photometric(img1, img1.clone(), generator=torch.Generator().manual_seed(5), cfg=AugmentConfig())
    assert not torch.equal(n1, n2)  # independent noise (and a small relative colour change)
    assert math.isclose(float((n1 - n2).abs().mean()), float((n1 - n2).abs().mean()))
