"""End-point error, over all valid pixels or a sub-mask (occluded, person, motion boundary)."""

from __future__ import annotations

import numpy as np
import torch


def epe_map(pred: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    """(B,2,H,W) x2 -> (B,H,W) Euclidean distance in pixels."""
    if pred.shape != gt.shape:
        raise ValueError(f"prediction {tuple(pred.shape)} and ground truth {tuple(gt.shape)} differ in shape")
    return torch.linalg.vector_norm(pred.float() - gt.float(), dim=1)


def masked_mean(values: torch.Tensor, mask: torch.Tensor | np.ndarray | None) -> float:
    """Mean over mask; NaN when the mask selects nothing (so callers can skip, not average 0s)."""
    if mask is None:
        return float(values.mean())
    mask = torch.as_tensor(np.asarray(mask) if not isinstance(mask, torch.Tensor) else mask).to(values.device).bool()
    mask = mask.reshape(values.shape)
    n = int(mask.sum())
    return float(values[mask].sum() / n) if n else float("nan")
