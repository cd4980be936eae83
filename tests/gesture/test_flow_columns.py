"""The recognizer computes flow only on the columns its centre test crop reads: the crop must
come out the same as from the whole field, and a band too narrow must be an error, not NaN."""

import pytest
import torch

from miburi.errors import DataError
from miburi.gesture.tsn.transforms import center_crop, crop_columns


def _field(n: int, h: int, w: int) -> torch.Tensor:
    """Affine camera motion plus a moving patch (the person): what the camera fit must separate."""
    ys, xs = torch.meshgrid(torch.linspace(-1, 1, h), torch.linspace(-1, 1, w), indexing="ij")
    f = torch.zeros(n, 4, h, w)
    for i in range(n):
        f[i, 0::2] = 0.3 + 0.2 * i * xs - 0.1 * ys
        f[i, 1::2] = -0.2 + 0.1 * xs + 0.15 * i * ys
    f[:, :, h // 3:h // 2, w // 2 - 6:w // 2 + 6] += torch.tensor([3.0, -2.0, 2.5, 1.0]).view(1, 4, 1, 1)
    return f


@pytest.mark.parametrize("w,h", [(160, 120), (320, 240), (64, 48)])  # an upscaling, a shrinking and a small grid
def test_the_centre_crop_of_the_columns_is_the_crop_of_the_whole_field(w, h):
    size = 112 if w > 64 else 28
    full = _field(3, h, w)
    c0, c1 = crop_columns(w, h, size)
    assert 0 < c0 < c1 < w  # landscape: the crop never reads the sides
    band = torch.full_like(full, float("nan"))
    band[..., c0:c1] = full[..., c0:c1]
    torch.testing.assert_close(center_crop(band, size), center_crop(full, size), atol=1e-3, rtol=0)
    for narrow in ((c0 + 3, c1), (c0, c1 - 3)):  # short on either side: the crop reads NaN
        cut = torch.full_like(full, float("nan"))
        cut[..., narrow[0]:narrow[1]] = full[..., narrow[0]:narrow[1]]
        with pytest.raises(DataError, match="NaN"):
            center_crop(cut, size)


def test_a_margin_widens_the_columns_within_the_field():
    c0, c1 = crop_columns(160, 120, 112)
    assert crop_columns(160, 120, 112, margin=8) == (c0 - 8, c1 + 8)
    assert crop_columns(160, 120, 112, margin=1000) == (0, 160)
    p0, p1 = crop_columns(120, 160, 112)  # portrait: the short side is the width, nearly all of it is read
    assert 0 <= p0 < p1 <= 120 and p1 - p0 >= 112 * 120 // 128


def test_camera_motion_is_fitted_on_the_known_pixels_only():
    from miburi.gesture.tsn.transforms import compensate_camera

    full = _field(2, 60, 80)
    part = full.clone()
    part[..., :20] = float("nan")
    out = compensate_camera(part)
    assert torch.isnan(out[..., :20]).all() and torch.isfinite(out[..., 20:]).all()
    torch.testing.assert_close(out[..., 20:], compensate_camera(full)[..., 20:], atol=1e-3, rtol=0)
    still = torch.nan_to_num(out)
    still[:, :, 20:30, 34:46] = 0  # the moving patch is the only motion left
    assert float(still.abs().max()) < 1e-3
