import pytest
import torch


@pytest.fixture(scope="module")
def one_thread():
    """Tiny models scale poorly past one thread, and one thread stays steady on a shared machine."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
