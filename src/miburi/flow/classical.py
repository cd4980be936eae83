"""Classical (non-learned) flow methods behind the same nn.Module contract as the networks.

They are the baselines of the paper's Table IV ("TSN (default)" uses TV-L1) and a CPU fallback
for live use, so anything that accepts a flow network accepts these unchanged:
``method(img1, img2)`` with (B,3,H,W) float RGB in [0,1] -> ``{"flow": (B,2,H,W) float32}``
in pixels, flow from img1 to img2 (img1(x) ~ img2(x + flow(x))). OpenCV works on 8-bit grey
images one pair at a time, so a batch is a loop; the result lands on the input's device.
"""

from __future__ import annotations

import contextlib
import threading
from typing import Callable

import cv2
import numpy as np
import torch
from torch import nn

from miburi.errors import MiburiError

# Farneback: pyramid scale 0.5, 3 levels, window 15, 3 iterations, poly_n 5, poly_sigma 1.2 —
# the values of OpenCV's own sample and most tutorials
_FARNEBACK = dict(pyr_scale=0.5, levels=3, winsize=15, iterations=3, poly_n=5, poly_sigma=1.2, flags=0)
_DIS_PRESETS = {
    "dis-ultrafast": (cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST, {}),
    "dis-fast": (cv2.DISOPTICAL_FLOW_PRESET_FAST, {}),
    "dis-medium": (cv2.DISOPTICAL_FLOW_PRESET_MEDIUM, {}),
    # DIS-medium's patch search without its variational refinement, and with sparser patches too
    # (patch stride 4-6 of the 8 px patches: the cost falls with the patch count): the cheaper points
    # between medium and fast for the per-clip budget (timed and scored in docs/performance.md)
    "dis-medium-novr": (cv2.DISOPTICAL_FLOW_PRESET_MEDIUM, {"VariationalRefinementIterations": 0}),
    "dis-medium-s4": (cv2.DISOPTICAL_FLOW_PRESET_MEDIUM, {"VariationalRefinementIterations": 0, "PatchStride": 4}),
    "dis-medium-s5": (cv2.DISOPTICAL_FLOW_PRESET_MEDIUM, {"VariationalRefinementIterations": 0, "PatchStride": 5}),
    "dis-medium-s6": (cv2.DISOPTICAL_FLOW_PRESET_MEDIUM, {"VariationalRefinementIterations": 0, "PatchStride": 6}),
}


def _to_grey_u8(batch: torch.Tensor) -> list[np.ndarray]:
    """(B,3|1,H,W) float [0,1] -> B uint8 grey images (OpenCV's methods want 8-bit grey)."""
    arr = batch.detach().to("cpu", torch.float32).clamp(0, 1).mul_(255).round_().to(torch.uint8).numpy()
    if arr.shape[1] == 1:
        return [np.ascontiguousarray(a[0]) for a in arr]
    return [cv2.cvtColor(np.ascontiguousarray(a.transpose(1, 2, 0)), cv2.COLOR_RGB2GRAY) for a in arr]


class ClassicalFlow(nn.Module):
    """Runs a per-pair OpenCV flow function over a batch. Holds no parameters and no cv2 state
    (solvers are built per call, cheaply), so the module can be deep-copied and pickled."""

    def __init__(self, name: str, *, threads: int | None = None) -> None:
        super().__init__()
        self.name = name  # the function is looked up by name so the module stays picklable
        self.threads = threads

    def extra_repr(self) -> str:
        return f"name={self.name!r}, threads={self.threads}"

    @contextlib.contextmanager
    def cv2_threads(self):
        """OpenCV's thread count set to `threads` for the duration (a process-wide setting)."""
        before = cv2.getNumThreads()
        if self.threads is not None:
            cv2.setNumThreads(self.threads)
        try:
            yield
        finally:
            if self.threads is not None:
                cv2.setNumThreads(before)

    def forward(self, img1: torch.Tensor, img2: torch.Tensor) -> dict[str, torch.Tensor]:
        if img1.ndim != 4 or img1.shape != img2.shape or img1.shape[1] not in (1, 3):
            raise ValueError(f"need two (B,3,H,W) images of the same shape, "
                             f"got {tuple(img1.shape)} and {tuple(img2.shape)}")
        b, _, h, w = img1.shape
        if self.name == "zero":
            return {"flow": torch.zeros(b, 2, h, w, dtype=torch.float32, device=img1.device)}
        with self.cv2_threads():
            fn = _REGISTRY[self.name]
            flows = [fn(a, c) for a, c in zip(_to_grey_u8(img1), _to_grey_u8(img2))]
        out = torch.from_numpy(np.stack(flows).astype(np.float32, copy=False)).permute(0, 3, 1, 2)
        return {"flow": out.contiguous().to(img1.device)}


def _tvl1(epsilon: float) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    # OpenCV defaults (tau .25, lambda .15, theta .3, 5 scales, 5 warps) but the stopping
    # tolerance: .01 is what TSN's dense_flow / denseflow extraction runs
    def run(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return cv2.optflow.DualTVL1OpticalFlow_create(epsilon=epsilon).calc(a, b, None)
    return run


# tvl1-fast stops at a 3x looser tolerance: on the gesture clips' small motion it is several times
# faster for about the same EPE on the person, which makes a TV-L1 study of hundreds of clips fit
# a CPU day; on large moves it is worse. The measurements: docs/results.md, Table IV's notes.
TVL1_FAST_EPSILON = 0.03


def _farneback(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return cv2.calcOpticalFlowFarneback(a, b, None, **_FARNEBACK)


_LOCAL = threading.local()  # per-thread solver instances: OpenCV's are not thread-safe


def _dis(preset: int, settings: dict[str, int]) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    def run(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        # a reused instance keeps its pyramid buffers (nearly half the time per pair). One instance per frame size: on a frame too small for its patch size and scales,
        # calc() shrinks them for good, so an instance shared across sizes would change later
        # results. calc() is given no initial flow, so nothing else carries over between pairs.
        cache = _LOCAL.__dict__.setdefault("dis", {})
        key = (preset, tuple(sorted(settings.items())), a.shape)
        if key not in cache:
            if len(cache) >= 8:  # data sets of many sizes: keep the newest few
                cache.pop(next(iter(cache)))
            cache[key] = cv2.DISOpticalFlow_create(preset)
            for name, value in settings.items():
                getattr(cache[key], f"set{name}")(value)
        return cache[key].calc(a, b, None)
    return run


def _zero(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.zeros(a.shape + (2,), np.float32)


_REGISTRY: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    "tvl1": _tvl1(0.01),
    "tvl1-fast": _tvl1(TVL1_FAST_EPSILON),
    "farneback": _farneback,
    **{name: _dis(preset, settings) for name, (preset, settings) in _DIS_PRESETS.items()},
    "zero": _zero,
}


def solve_pair(method: ClassicalFlow, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(H,W,2) float32 flow of two uint8 grey frames: the module's per-pair step, for callers
    that already hold grey frames (miburi.flow.frames)."""
    return _REGISTRY[method.name](a, b)


def list_classical() -> list[str]:
    """Names accepted by :func:`create_classical`."""
    return list(_REGISTRY)


def create_classical(name: str, *, threads: int | None = None) -> ClassicalFlow:
    """Build a classical flow method; ``threads`` sets cv2's thread count during each call."""
    if name not in _REGISTRY:
        raise MiburiError(f"unknown classical flow method {name!r}; known: {', '.join(_REGISTRY)}")
    if threads is not None and threads < 0:
        raise MiburiError(f"threads must be >= 0, got {threads}")
    return ClassicalFlow(name, threads=threads)
