"""miburi.flow.frames: the uint8 fast path gives the module path's fields exactly."""

import numpy as np
import pytest
import torch

from miburi.errors import DataError
from miburi.flow.classical import create_classical
from miburi.flow.frames import frames_tensor, pair_flow
from miburi.flow.models import create_model
from miburi.flow.pooled import PooledFlow


@pytest.fixture(scope="module")
def clip():
    """A textured square moving 2 px right per frame over noise: 6 frames of 96x64 RGB."""
    rng = np.random.default_rng(0)
    bg = rng.integers(0, 255, (64, 96, 3), dtype=np.uint8)
    tex = rng.integers(0, 255, (20, 20, 3), dtype=np.uint8)
    frames = []
    for t in range(6):
        f = bg.copy()
        f[20:40, 10 + 2 * t:30 + 2 * t] = tex
        frames.append(f)
    return np.stack(frames)


@pytest.mark.parametrize("pool", [1, 2])
@pytest.mark.parametrize("workers", [1, 2])
def test_classical_fields_equal_the_module_path(clip, pool, workers):
    method = create_classical("dis-fast")
    method = PooledFlow(method, pool) if pool > 1 else method
    starts = np.array([0, 2, 3, 4])
    ref = method(frames_tensor(clip[starts]), frames_tensor(clip[starts + 1]))["flow"]
    out = pair_flow(method, clip, starts, workers=workers)
    assert out.shape == (4, 2, 64 // pool, 96 // pool)
    assert torch.equal(out, ref)


def test_networks_take_the_tensor_path_in_batches(clip):
    torch.manual_seed(0)
    net = create_model("flownets", width=0.25).eval()
    with torch.inference_mode():
        out = pair_flow(net, clip, [0, 1, 2], batch=2)
        ref = net(frames_tensor(clip[[0, 1, 2]]), frames_tensor(clip[[1, 2, 3]]))["flow"]
    assert out.shape == (3, 2, 64, 96)
    torch.testing.assert_close(out, ref, rtol=1e-4, atol=1e-4)


def test_bad_input_is_a_clear_error(clip):
    method = create_classical("dis-fast")
    with pytest.raises(DataError, match="uint8"):
        pair_flow(method, clip.astype(np.float32), [0])
    with pytest.raises(DataError, match="outside a clip of 6 frames"):
        pair_flow(method, clip, [5])
    with pytest.raises(DataError, match="no frame pairs"):
        pair_flow(method, clip, [])
