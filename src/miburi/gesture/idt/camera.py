"""Camera-motion estimation for iDT: a RANSAC homography between consecutive frames.

As in Wang & Schmid, correspondences come from two complementary sources: the dense flow
sampled at good features (many, but biased toward the flow's smoothing) and sparse feature
matches (Lucas-Kanade here, SURF in the release). The release also masks out people found by
a human detector so that a large moving person cannot pull the homography; that detector is
out of scope here, so the RANSAC consensus alone must reject the person: true when a textured
background dominates the frame, as behind a person facing a robot, but a person filling the
frame in front of a blank wall can be mistaken for camera motion and lose trajectories.
"""

from __future__ import annotations

import cv2
import numpy as np

MIN_MATCHES = 50  # fewer correspondences than this: keep the identity (the release's values)
MIN_INLIERS = 25
RANSAC_PX = 1.0
LK_POINTS = 300  # strongest corners also tracked by pyramidal Lucas-Kanade


def corners(prev: np.ndarray, *, max_points: int = 1000) -> np.ndarray:
    """(N, 2) good features of `prev`, strongest first (the release's 1000, 0.001, 3 px)."""
    pts = cv2.goodFeaturesToTrack(prev, max_points, 0.001, 3)
    return np.zeros((0, 2), np.float32) if pts is None else pts.reshape(-1, 2).astype(np.float32)


def flow_matches(p0: np.ndarray, flow: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (rounded, as the release) and where `flow` carries them."""
    h, w = flow.shape[:2]
    xi = np.clip(np.rint(p0[:, 0]).astype(np.intp), 0, w - 1)
    yi = np.clip(np.rint(p0[:, 1]).astype(np.intp), 0, h - 1)
    q = np.stack([xi, yi], axis=1).astype(np.float32)
    return q, q + flow[yi, xi]


def lk_matches(prev: np.ndarray, cur: np.ndarray, p0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel matches by pyramidal Lucas-Kanade, kept where tracking back lands within
    0.5 px of the start. Independent of the dense flow's smoothing, so the two sources
    disagree where the flow is wrong; this takes the role of the release's SURF matches
    (SURF is patented and not in OpenCV builds)."""
    if len(p0) == 0:
        return p0, p0
    args = dict(winSize=(15, 15), maxLevel=3, criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01))
    p1, ok1, _ = cv2.calcOpticalFlowPyrLK(prev, cur, p0.reshape(-1, 1, 2), None, **args)
    back, ok2, _ = cv2.calcOpticalFlowPyrLK(cur, prev, p1, None, **args)
    good = (ok1.ravel() == 1) & (ok2.ravel() == 1) & (np.linalg.norm(back.reshape(-1, 2) - p0, axis=1) < 0.5)
    return p0[good], p1.reshape(-1, 2)[good]


def estimate_homography(prev: np.ndarray, cur: np.ndarray, flow: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """(H, inliers): H (3x3 float64) maps points of grey frame `prev` to `cur`; the identity
    (with 0 inliers) when the evidence is too thin to trust."""
    p0 = corners(prev)
    a, b = lk_matches(prev, cur, p0[:LK_POINTS])
    if flow is not None:
        f0, f1 = flow_matches(p0, flow)
        a, b = np.concatenate([f0, a]), np.concatenate([f1, b])
    if len(a) > MIN_MATCHES:
        H, mask = cv2.findHomography(a, b, cv2.RANSAC, RANSAC_PX)
        if H is not None and mask is not None and int(mask.sum()) > MIN_INLIERS and np.isfinite(H).all():
            return H / H[2, 2], int(mask.sum())
    return np.eye(3), 0


def corner_shift(H: np.ndarray, width: int, height: int) -> float:
    """Largest displacement H gives a frame corner: how far from 'no camera motion' H is."""
    c = np.array([[0, 0], [width - 1, 0], [0, height - 1], [width - 1, height - 1]], np.float64)
    m = cv2.perspectiveTransform(c[None], H)[0]
    return float(np.abs(m - c).max())


def warp_to_previous(prev: np.ndarray, cur: np.ndarray, H: np.ndarray) -> np.ndarray:
    """`cur` resampled into `prev`'s camera (out(x) = cur(H x)); pixels that fall outside
    `cur` are taken from `prev`, so they show no motion, as the release does."""
    h, w = cur.shape
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    out = cv2.warpPerspective(cur, H, (w, h), flags=flags, borderMode=cv2.BORDER_CONSTANT)
    inside = cv2.warpPerspective(np.ones_like(cur), H, (w, h), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                                 borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return np.where(inside > 0, out, prev)


def compensate_flow(flow: np.ndarray, H: np.ndarray) -> np.ndarray:
    """The flow from `prev` to the warped `cur`, from the flow to `cur` itself:
    x -> H^-1 (x + flow(x)) - x. Exact for the given flow; used when the camera barely moves,
    where re-estimating flow on the warped frame would give the same field at twice the cost."""
    h, w = flow.shape[:2]
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    dst = np.stack([xs + flow[..., 0], ys + flow[..., 1]], axis=-1).reshape(1, -1, 2)
    back = cv2.perspectiveTransform(dst.astype(np.float64), np.linalg.inv(H)).reshape(h, w, 2)
    return (back - np.stack([xs, ys], axis=-1)).astype(np.float32)
