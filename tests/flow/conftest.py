import pytest
import torch


@pytest.fixture(scope="module")
def one_thread():
    """Tiny models scale poorly past one thread, and one thread stays steady on a shared machine."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="session")
def tiny_chairs(tmp_path_factory):
    """6 Chairs-synth pairs of 128x96 (4 train, 2 test): enough for a few training steps."""
    from miburi.flow.data.synth_chairs import generate_chairs

    root = tmp_path_factory.mktemp("tiny_chairs")
    generate_chairs(root, pairs=6, width=128, height=96, seed=3, workers=1, test_fraction=0.34, progress=False)
    return root
