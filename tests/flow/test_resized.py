import pytest
import torch
from torch import nn

from miburi.flow.methods import load_method
from miburi.flow.resized import AtSize


class ConstantFlow(nn.Module):
    """1 px to the right and 2 px down at whatever size it is given; remembers that size."""

    model_name = "constant"

    def forward(self, img1, img2):
        self.seen = tuple(img1.shape[-2:])
        b, _, h, w = img1.shape
        flow = torch.empty(b, 2, h, w)
        flow[:, 0], flow[:, 1] = 1.0, 2.0
        return {"flow": flow}


def test_flow_at_a_smaller_size_comes_back_at_input_size_in_input_pixels():
    inner = ConstantFlow()
    method = AtSize(inner, (40, 30))
    out = method(torch.rand(2, 3, 60, 80), torch.rand(2, 3, 60, 80))["flow"]
    assert inner.seen == (30, 40)
    assert out.shape == (2, 2, 60, 80)
    assert torch.allclose(out[:, 0], torch.full((2, 60, 80), 2.0)) and torch.allclose(out[:, 1], torch.full((2, 60, 80), 4.0))
    assert method.model_name == "constant"  # the wrapped method's attributes show through
    same = AtSize(inner, (80, 60))(torch.rand(1, 3, 60, 80), torch.rand(1, 3, 60, 80))["flow"]
    assert torch.equal(same, torch.tensor([1.0, 2.0]).view(1, 2, 1, 1).expand(1, 2, 60, 80))


def test_a_real_method_at_half_size_recovers_a_translation():
    img = torch.rand(1, 3, 96, 128)
    img = torch.nn.functional.avg_pool2d(img, 5, 1, 2)  # smooth texture: trackable at half size
    moved = torch.roll(img, shifts=(0, 4), dims=(2, 3))  # 4 px right at full size, 2 px at half
    flow = AtSize(load_method("dis-medium"), (64, 48))(img, moved)["flow"][0, :, 24:72, 32:96]
    assert flow[0].median().item() == pytest.approx(4.0, abs=0.5)
    assert flow[1].median().abs().item() < 0.5


def test_bad_sizes_and_shapes_are_value_errors():
    with pytest.raises(ValueError, match="positive"):
        AtSize(ConstantFlow(), (0, 10))
    with pytest.raises(ValueError, match="one shape"):
        AtSize(ConstantFlow(), (8, 8))(torch.rand(1, 3, 16, 16), torch.rand(1, 3, 16, 20))
