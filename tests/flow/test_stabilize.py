"""Camera-motion removal: the affine part of a field goes, what moved in the scene stays."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from miburi.flow.stabilize import StabilizedFlow, camera_motion, stabilize

H, W = 60, 80


def _scene(rng) -> tuple[torch.Tensor, torch.Tensor]:
    """(flow = camera affine + a moving hand + noise, the hand's own motion)."""
    ys, xs = np.meshgrid(np.linspace(-1, 1, H), np.linspace(-1, 1, W), indexing="ij")
    cam = np.stack([0.3 + 0.4 * xs - 0.2 * ys, -0.1 + 0.2 * xs + 0.3 * ys])  # rotation, zoom, shift
    hand = np.zeros((2, H, W))
    hand[:, 20:34, 30:44] = np.array([3.0, -2.0])[:, None, None]  # ~4 % of the frame
    flow = cam + hand + rng.normal(0, 0.05, (2, H, W))
    return torch.tensor(flow[None], dtype=torch.float32), torch.tensor(hand[None], dtype=torch.float32)


def test_the_camera_goes_and_the_hand_stays():
    flow, hand = _scene(np.random.default_rng(0))
    out = stabilize(flow)
    background = hand.norm(dim=1) == 0
    assert out.norm(dim=1)[background].mean() < 0.075  # the noise alone is 0.063; the camera was ~0.5 px
    assert flow.norm(dim=1)[background].mean() > 0.3
    assert torch.allclose(out[:, :, 20:34, 30:44].mean(dim=(2, 3)), torch.tensor([[3.0, -2.0]]), atol=0.1)


def test_fields_of_a_batch_are_fitted_each_on_its_own():
    a, _ = _scene(np.random.default_rng(1))
    b = torch.zeros_like(a)
    both = camera_motion(torch.cat([a, b]))
    assert torch.allclose(both[1], torch.zeros_like(b[0]), atol=1e-4)
    assert torch.allclose(both[0], camera_motion(a)[0], atol=1e-4)


def test_gradients_reach_the_flow_and_shapes_are_checked():
    flow, _ = _scene(np.random.default_rng(2))
    flow.requires_grad_(True)
    stabilize(flow).square().sum().backward()
    assert flow.grad is not None and flow.grad.abs().sum() > 0
    with pytest.raises(ValueError, match=r"\(B,2,H,W\)"):
        stabilize(torch.zeros(2, H, W))


def test_a_wrapped_method_answers_for_the_method():
    class Const(torch.nn.Module):
        model_name = "const"

        def forward(self, img1, img2):
            return {"flow": torch.ones(img1.shape[0], 2, H, W)}

    m = StabilizedFlow(Const())
    out = m(torch.zeros(1, 3, H, W), torch.zeros(1, 3, H, W))["flow"]
    assert m.model_name == "const" and out.abs().max() < 1e-4  # a uniform shift is all camera
