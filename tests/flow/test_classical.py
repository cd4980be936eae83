"""Classical flow methods: network contract, registry errors, and a known translation recovered."""

import copy
import pickle

import cv2
import numpy as np
import pytest
import torch

from miburi.errors import MiburiError
from miburi.flow.classical import create_classical, list_classical
from miburi.flow.warp import backward_warp

H, W = 96, 128
SHIFTS = [(2.0, -1.0), (-1.0, 1.5)]  # (u, v) per batch element, pixels
EPE_LIMIT = {"tvl1": 0.5, "tvl1-fast": 0.5, "farneback": 0.5, "dis-medium": 0.5, "dis-fast": 1.0, "dis-ultrafast": 1.0,
             "dis-medium-novr": 1.0, "dis-medium-s4": 1.0, "dis-medium-s5": 1.0, "dis-medium-s6": 1.0}


@pytest.fixture(scope="module")
def pair():
    """Smooth random texture; frame 2 is frame 1 translated by SHIFTS (img1(x) = img2(x + d)).

    Frame 2 is made by warping a larger texture with the exact bilinear warp, so a subpixel
    shift has exact ground truth too.
    """
    rng = np.random.default_rng(0)
    tex = cv2.GaussianBlur(rng.random((H + 16, W + 16)).astype(np.float32), (0, 0), 2.0)
    tex = (tex - tex.min()) / (tex.max() - tex.min())
    big = torch.from_numpy(tex).expand(1, 3, -1, -1).contiguous()
    img1 = big[..., 8:8 + H, 8:8 + W].expand(len(SHIFTS), -1, -1, -1).contiguous()
    flow = torch.zeros(len(SHIFTS), 2, H + 16, W + 16)
    for i, (u, v) in enumerate(SHIFTS):
        flow[i, 0], flow[i, 1] = -u, -v  # img2(y) = tex(y - d)
    img2, _ = backward_warp(big.expand(len(SHIFTS), -1, -1, -1), flow)
    return img1, img2[..., 8:8 + H, 8:8 + W].contiguous()


def test_registry():
    names = list_classical()
    assert names == ["tvl1", "tvl1-fast", "farneback", "dis-ultrafast", "dis-fast", "dis-medium", "dis-medium-novr",
                     "dis-medium-s4", "dis-medium-s5", "dis-medium-s6", "zero"]
    with pytest.raises(MiburiError) as ei:
        create_classical("raft")
    assert "raft" in str(ei.value) and all(n in str(ei.value) for n in names)


@pytest.mark.parametrize("name", list(EPE_LIMIT))
def test_recovers_translation(pair, name):
    img1, img2 = pair
    method = create_classical(name)
    assert isinstance(method, torch.nn.Module) and list(method.parameters()) == []
    out = method(img1, img2)
    flow = out["flow"]
    assert flow.dtype == torch.float32 and flow.shape == (len(SHIFTS), 2, H, W)
    for i, (u, v) in enumerate(SHIFTS):
        inner = flow[i, :, 12:-12, 12:-12]
        epe = torch.hypot(inner[0] - u, inner[1] - v).mean().item()
        assert epe < EPE_LIMIT[name], f"{name} shift {(u, v)}: EPE {epe:.3f}"


def test_zero_is_exactly_zero(pair):
    img1, img2 = pair
    flow = create_classical("zero")(img1, img2)["flow"]
    assert flow.dtype == torch.float32 and flow.shape == (2, 2, H, W) and not flow.any()


def test_threads_restored_and_module_copyable(pair):
    img1, img2 = pair
    before = cv2.getNumThreads()
    method = create_classical("dis-ultrafast", threads=1)
    flow = method(img1[:1], img2[:1])["flow"]
    assert cv2.getNumThreads() == before
    again = pickle.loads(pickle.dumps(copy.deepcopy(method)))
    assert torch.equal(again(img1[:1], img2[:1])["flow"], flow)  # DIS is deterministic


def test_grey_input_and_bad_shapes(pair):
    img1, img2 = pair
    method = create_classical("farneback")
    grey = method(img1[:1, :1], img2[:1, :1])["flow"]
    np.testing.assert_allclose(grey.numpy(), method(img1[:1], img2[:1])["flow"].numpy(), atol=1e-5)
    with pytest.raises(ValueError, match=r"\(1, 3, 96, 128\)"):
        method(img1[:1], img2[:1, :, :50])
    with pytest.raises(MiburiError, match="threads"):
        create_classical("tvl1", threads=-1)


def test_dis_results_do_not_depend_on_what_ran_before():
    """OpenCV's DIS shrinks its patch size for good on a small frame; reused solvers must not carry that."""
    rng = np.random.default_rng(3)
    a = rng.integers(0, 255, (64, 96, 3), dtype=np.uint8)
    b = np.roll(a, 2, axis=1)
    to = lambda x: torch.from_numpy(x).permute(2, 0, 1)[None].float() / 255  # noqa: E731
    method = create_classical("dis-fast")
    before = method(to(a), to(b))["flow"]
    tiny = rng.integers(0, 255, (24, 32, 3), dtype=np.uint8)
    method(to(tiny), to(tiny))
    assert torch.equal(method(to(a), to(b))["flow"], before)


def test_dis_variants_are_their_own_solvers(pair):
    """The medium variants set their parameters on their own instances: each gives its own field,
    and dis-medium's is unchanged by having run them."""
    img1, img2 = pair
    medium = create_classical("dis-medium")(img1, img2)["flow"]
    novr = create_classical("dis-medium-novr")(img1, img2)["flow"]
    s4 = create_classical("dis-medium-s4")(img1, img2)["flow"]
    s6 = create_classical("dis-medium-s6")(img1, img2)["flow"]
    assert not torch.equal(novr, medium) and not torch.equal(s4, novr) and not torch.equal(s6, s4)
    assert torch.equal(create_classical("dis-medium")(img1, img2)["flow"], medium)
