"""HOG / HOF / MBH along trajectories, as the iDT code computes them.

Per frame and scale, every orientation field (image gradient, flow, flow gradient) becomes an
integral histogram: each pixel's magnitude split linearly between its two nearest orientation
bins, then summed over the image. A cell of any trajectory is then four lookups per bin, so the
cost is one pass per frame however many thousand trajectories there are. A trajectory's
volume is N=32 px x L=15 frames in nxy x nxy x nt = 2x2x3 cells; per-frame cell histograms are
summed over the 5 frames of their temporal cell and averaged, as in Wang et al.'s release.
"""

from __future__ import annotations

import cv2
import numpy as np

PATCH = 32  # N: side of the spatial volume around a point, pixels at the trajectory's scale
NXY = 2  # spatial cells per side
NT = 3  # temporal cells along the trajectory
BINS = {"hog": 8, "hof": 9, "mbhx": 8, "mbhy": 8}  # HOF's 9th bin counts (near) zero motion
MIN_FLOW = 0.4  # px/frame below which flow goes to HOF's zero bin (the release's value)
EPSILON = 0.05  # added to each cell bin so empty cells normalise gracefully (the release's value)
NAMES = ("hog", "hof", "mbhx", "mbhy")
FRAME_DIMS = {k: NXY * NXY * b for k, b in BINS.items()}  # per-frame cell histograms
DIMS = {**{k: NT * d for k, d in FRAME_DIMS.items()}, "traj": 30}  # 96, 108, 96, 96, 30
FRAME_SLICES: dict[str, slice] = {}
_o = 0
for _k in NAMES:
    FRAME_SLICES[_k] = slice(_o, _o + FRAME_DIMS[_k])
    _o += FRAME_DIMS[_k]
FRAME_WIDTH = _o  # 132: the per-frame descriptor of all four kinds, concatenated


def orientation_bins(dx: np.ndarray, dy: np.ndarray, nbins: int, *, zero_bin: bool = False):
    """Per pixel (flattened): the two adjacent orientation bins and the magnitude's linear
    split between them. With `zero_bin`, vectors shorter than MIN_FLOW give weight 1 to the
    last bin instead (HOF)."""
    nb = nbins - 1 if zero_bin else nbins
    mag, ang = cv2.cartToPolar(dx.astype(np.float32), dy.astype(np.float32), angleInDegrees=True)
    fbin = ang.ravel() * np.float32(nb / 360.0)
    f0 = np.floor(fbin)
    m = mag.ravel()
    m1 = (fbin - f0) * m  # all float32: mixing in int32 would promote to float64
    m0 = m - m1
    b0 = f0.astype(np.intp)
    b0[b0 >= nb] = 0  # an angle of exactly 360 degrees
    b1 = b0 + 1
    b1[b1 == nb] = 0
    if zero_bin:
        still = m <= MIN_FLOW
        b0[still], m0[still], m1[still] = nb, 1.0, 0.0
    return b0, b1, m0, m1


def _sobel(img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # the release's 1-tap [-1, 0, 1] derivative, no smoothing
    return cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=1), cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=1)


def orientation_integral(dx: np.ndarray, dy: np.ndarray, nbins: int, *, zero_bin: bool = False) -> np.ndarray:
    """(H+1, W+1, nbins) integral of the per-pixel orientation histograms of a vector field.
    float32 like the release: a cell's sum loses ~1e-7 of the image's total, far below the
    EPSILON every bin gets. (One call per kind: OpenCV's integral is ~3x slower per channel
    on 33 stacked channels than on 8.)"""
    h, w = dx.shape
    b0, b1, m0, m1 = orientation_bins(dx, dy, nbins, zero_bin=zero_bin)
    hist = np.zeros(h * w * nbins, np.float32)
    base = np.arange(0, h * w * nbins, nbins, dtype=np.intp)
    hist[base + b0] = m0  # b0 != b1 for every pixel, so the two writes never collide
    hist[base + b1] += m1
    return cv2.integral(hist.reshape(h, w, nbins), sdepth=cv2.CV_32F)


def frame_integrals(grey: np.ndarray, flow: np.ndarray) -> dict[str, np.ndarray]:
    """The four integral histograms of one frame: HOG of `grey`, HOF and MBHx/MBHy of `flow`
    (the camera-compensated flow from this frame to the next)."""
    u, v = np.ascontiguousarray(flow[..., 0]), np.ascontiguousarray(flow[..., 1])
    fields = {"hog": _sobel(grey), "hof": (u, v), "mbhx": _sobel(u), "mbhy": _sobel(v)}
    return {k: orientation_integral(*fields[k], BINS[k], zero_bin=k == "hof") for k in NAMES}


def patch_corners(points: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Top-left corners of the PATCH x PATCH boxes centred on `points`, kept inside the image."""
    x = np.clip(np.rint(points[:, 0]).astype(np.intp) - PATCH // 2, 0, width - PATCH)
    y = np.clip(np.rint(points[:, 1]).astype(np.intp) - PATCH // 2, 0, height - PATCH)
    return x, y


def frame_descriptors(integrals: dict[str, np.ndarray], points: np.ndarray) -> np.ndarray:
    """(N, FRAME_WIDTH) per-frame HOG|HOF|MBHx|MBHy cell histograms of the boxes at `points`:
    cells ordered x-major like the release, each bin clamped at 0 (rounding) plus EPSILON.
    Four lookups per cell and bin, one gather per kind."""
    rows, cols = integrals["hog"].shape[:2]
    x, y = patch_corners(points, cols - 1, rows - 1)
    step = PATCH // NXY
    c = np.arange(NXY) * step
    i00 = (y[:, None, None] + c[None, :]) * cols + (x[:, None, None] + c[:, None])  # (N, cx, cy)
    corners = (i00 + (step * cols + step), i00, i00 + step, i00 + step * cols)  # + + - -
    out = []
    for k in NAMES:
        flat = integrals[k].reshape(rows * cols, -1)
        s = flat[corners[0]] + flat[corners[1]] - flat[corners[2]] - flat[corners[3]]
        out.append((np.maximum(s, 0.0) + np.float32(EPSILON)).reshape(len(points), FRAME_DIMS[k]))
    return np.concatenate(out, axis=1)


def root_normalise(desc: np.ndarray) -> np.ndarray:
    """RootSIFT (L1, then square root), which Wang & Schmid apply to HOG/HOF/MBH before PCA."""
    s = desc.sum(axis=1, keepdims=True)
    return np.sqrt(desc / np.maximum(s, 1e-12)).astype(np.float32)


def finish(acc: np.ndarray, frames_per_cell: int) -> dict[str, np.ndarray]:
    """Per-trajectory accumulators (N, NT, FRAME_WIDTH) -> {kind: (N, DIMS[kind])}."""
    avg = acc / float(frames_per_cell)
    return {k: root_normalise(avg[:, :, FRAME_SLICES[k]].reshape(len(acc), DIMS[k])) for k in NAMES}
