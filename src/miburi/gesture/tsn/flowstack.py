"""From frames to TSN's flow stacks, shared by training (on-the-fly / end-to-end) and the
recognizer, so both feed the network exactly the same thing."""

from __future__ import annotations

import numpy as np
import torch

from miburi.errors import DataError
from miburi.flow.frames import frames_tensor, pair_flow

from .sampling import eval_offsets, snippet_fields

__all__ = ["SnippetFields", "compute_flow", "eval_stacks", "frames_tensor", "stack_fields"]


def compute_flow(method: torch.nn.Module, img1: torch.Tensor, img2: torch.Tensor, *, batch: int = 16) -> torch.Tensor:
    """Flow (N,2,H,W) px of N pairs of (N,3,H,W) images, `batch` pairs per forward pass.
    Gradients flow when enabled (end-to-end training)."""
    if img1.shape[0] == 0:
        raise DataError("no frame pairs to compute flow for")
    if torch.is_grad_enabled():  # frames_tensor gives channels-last views; torch 2.13's CPU backward of the
        img1, img2 = img1.contiguous(), img2.contiguous()  # BN-block networks segfaults on them (FlowNetS does not)
    out = [method(img1[i:i + batch], img2[i:i + batch])["flow"] for i in range(0, img1.shape[0], batch)]
    return torch.cat(out).float()


def stack_fields(fields: torch.Tensor, index: torch.Tensor | np.ndarray) -> torch.Tensor:
    """fields (F,C,H,W), index (S,L) of fields -> (S, C*L, H, W), channels x1,y1,x2,y2,... (C=2)"""
    idx = torch.as_tensor(np.asarray(index), dtype=torch.long, device=fields.device)
    s, l = idx.shape
    return fields[idx.reshape(-1)].reshape(s, fields.shape[1] * l, *fields.shape[-2:])


class SnippetFields:
    """A clip's snippets as its distinct flow fields (F, 2, H, W) and the fields of each snippet
    (S, L). Overlapping snippets share fields (25 snippets of 10 read 119 of a 4 s clip's fields
    250 times), so per-field work, such as the test transform, is done once per field."""

    def __init__(self, fields: torch.Tensor, index: torch.Tensor | np.ndarray) -> None:
        self.fields = fields
        self.index = torch.as_tensor(np.asarray(index), dtype=torch.long, device=fields.device)
        if self.index.ndim != 2 or fields.ndim != 4:
            raise ValueError(f"fields (F, C, H, W) and index (S, L), got {tuple(fields.shape)}, {tuple(self.index.shape)}")

    @property
    def shape(self) -> tuple[int, int, int, int]:
        s, l = self.index.shape
        return (s, self.fields.shape[1] * l, *self.fields.shape[-2:])

    def stacks(self) -> torch.Tensor:
        return self.gather(self.fields)

    def gather(self, per_field: torch.Tensor) -> torch.Tensor:
        """(..., F, C, h, w) per-field results -> (..., S, C*L, h, w) stacks, as `stack_fields`."""
        lead, (c, h, w) = per_field.shape[:-4], per_field.shape[-3:]
        s, l = self.index.shape
        return per_field[..., self.index.reshape(-1), :, :, :].reshape(*lead, s, c * l, h, w)


def eval_stacks(method: torch.nn.Module, frames: np.ndarray, *, snippets: int, length: int,
                batch: int = 16, device: str | torch.device = "cpu", workers: int | None = None,
                as_fields: bool = False) -> torch.Tensor | SnippetFields:
    """(snippets, 2L, H, W) flow stacks of a clip's evenly spaced snippets (`as_fields`: as
    SnippetFields). Only the fields the snippets use are computed (each once), which is all of
    a short clip and a fraction of a long one."""
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise DataError(f"frames must be uint8 (T,H,W,3), got shape {tuple(frames.shape)}")
    n = frames.shape[0] - 1
    if n < 1:
        raise DataError(f"a clip of {frames.shape[0]} frame(s) has no motion; recognition needs >= 2 frames")
    index = snippet_fields(eval_offsets(n, snippets, length=length), n, length=length)
    needed, inverse = np.unique(index, return_inverse=True)
    fields = pair_flow(method, frames, needed, batch=batch, device=device, workers=workers)
    if as_fields:
        return SnippetFields(fields, inverse.reshape(index.shape))
    return stack_fields(fields, inverse.reshape(index.shape))
