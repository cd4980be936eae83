"""Motion-boundary masks, for reporting EPE where flow is hardest (and where silhouettes are).

A boundary is where neighbouring pixels' ground-truth flow differs by more than `threshold`
pixels. Forward differences are taken only between two valid pixels, so sparse ground truth
(KITTI) does not turn every hole edge into a boundary. The result is dilated by `radius` so
it covers the band where networks smear flow across the edge.
"""

from __future__ import annotations

import cv2
import numpy as np


def motion_boundary_mask(flow: np.ndarray, *, valid: np.ndarray | None = None,
                         threshold: float = 1.0, radius: int = 2) -> np.ndarray:
    """bool (H,W): pixels within `radius` of a flow jump larger than `threshold` px (valid only)."""
    flow = np.asarray(flow, np.float32)
    if flow.ndim != 3 or flow.shape[2] != 2:
        raise ValueError(f"flow must be (H,W,2), got {flow.shape}")
    h, w = flow.shape[:2]
    ok = np.ones((h, w), bool) if valid is None else np.asarray(valid, bool)
    edge = np.zeros((h, w), bool)
    jump_x = np.linalg.norm(flow[:, 1:] - flow[:, :-1], axis=2) > threshold
    jump_x &= ok[:, 1:] & ok[:, :-1]
    edge[:, 1:] |= jump_x
    edge[:, :-1] |= jump_x
    jump_y = np.linalg.norm(flow[1:] - flow[:-1], axis=2) > threshold
    jump_y &= ok[1:] & ok[:-1]
    edge[1:] |= jump_y
    edge[:-1] |= jump_y
    if radius > 0:
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
        edge = cv2.dilate(edge.astype(np.uint8), kernel) > 0
    return edge & ok
