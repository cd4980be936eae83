"""Flow of consecutive video frames, the way recognition and extraction need it.

Why a separate path for classical methods: their nn.Module contract takes float tensors, so a
uint8 clip went uint8 -> float -> uint8 grey once per pair side (each frame twice), costing
3-6 ms of a 10 ms DIS pair at 320x240. Here each frame becomes grey once, straight from uint8,
and the pairs are spread over threads (OpenCV releases the GIL, each thread keeps its own
solver). The fields are bit-identical to the module path; networks take the tensor path.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np
import torch

from miburi.errors import DataError
from miburi.utils.cores import usable_cores

from .classical import ClassicalFlow, solve_pair
from .pooled import pool_flow, unpooled


def frames_tensor(frames: np.ndarray | torch.Tensor, device: torch.device | str = "cpu") -> torch.Tensor:
    """uint8 (..., H, W, 3) RGB -> float (..., 3, H, W) in [0,1], the flow methods' input."""
    t = torch.as_tensor(np.ascontiguousarray(frames) if isinstance(frames, np.ndarray) else frames).to(device)
    return t.movedim(-1, -3).float().div_(255.0)


def default_workers() -> int:
    """Threads for classical pairs: torch's thread setting, which `--threads` already controls."""
    cores = usable_cores()
    return max(1, min(torch.get_num_threads(), cores))


def _classical(method) -> tuple[ClassicalFlow | None, int]:
    """(the classical method under any pooling, total pool factor), or (None, 1) for a network."""
    inner, factor = unpooled(method)
    return (inner, factor) if isinstance(inner, ClassicalFlow) else (None, 1)


def pair_flow(method: torch.nn.Module, frames: np.ndarray, starts, *, batch: int = 16,
              device: torch.device | str = "cpu", workers: int | None = None) -> torch.Tensor:
    """Flow (N,2,H',W') float32 px of frames[s] -> frames[s+1] for each s in `starts`.

    frames: uint8 (T,H,W,3) RGB. Classical methods (pooled or not) read the uint8 frames on
    `workers` threads; anything else gets float tensors, `batch` pairs per forward pass.
    """
    starts = np.asarray(starts, dtype=np.int64).reshape(-1)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise DataError(f"frames must be uint8 (T,H,W,3) RGB, got {frames.dtype} {tuple(frames.shape)}")
    if starts.size == 0:
        raise DataError("no frame pairs to compute flow for")
    if starts.min() < 0 or starts.max() + 1 >= frames.shape[0]:
        raise DataError(f"pair starts {starts.min()}..{starts.max()} outside a clip of {frames.shape[0]} frames")
    classical, factor = _classical(method)
    if classical is None:
        out = []
        for i in range(0, starts.size, batch):
            s = starts[i:i + batch]
            out.append(method(frames_tensor(frames[s], device), frames_tensor(frames[s + 1], device))["flow"])
        return torch.cat(out).float()
    used = np.unique(np.concatenate([starts, starts + 1]))
    grey = {int(i): cv2.cvtColor(np.ascontiguousarray(frames[i]), cv2.COLOR_RGB2GRAY) for i in used}
    n = workers or default_workers()

    def solve(s: int) -> torch.Tensor:
        # pooled here, per pair on its worker: the whole clip's full-size fields stacked, transposed
        # and pooled at once were ~0.09 s of memory traffic per 4 s clip (a fifth of its time)
        field = torch.from_numpy(solve_pair(classical, grey[s], grey[s + 1])).permute(2, 0, 1).contiguous()
        return pool_flow(field[None], factor)[0]

    with classical.cv2_threads():
        if n > 1 and starts.size > 1:
            with ThreadPoolExecutor(n) as pool:
                fields = list(pool.map(solve, starts.tolist()))
        else:
            fields = [solve(s) for s in starts.tolist()]
    return torch.stack(fields).float().to(device)
