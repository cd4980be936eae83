"""Improved dense trajectories (Wang & Schmid, ICCV 2013), vectorised over trajectories.

Points are sampled every `step` px on a pyramid of up to 8 scales 1/sqrt(2) apart, skipping
homogeneous areas (min eigenvalue of the structure tensor under `quality` x its frame maximum)
and cells that already hold a trajectory; every frame refills cells whose trajectory ended or
was lost. Each point moves by the 3x3-median of the Farneback flow at its rounded position for
L=15 frames; then trajectories that barely move, jump or wander (static / erratic / random) or
whose camera-compensated motion stays under a pixel (they follow the camera, not the actor) are
dropped. HOG/HOF/MBH are accumulated frame by frame from integral histograms (descriptors.py),
HOF/MBH on flow with the camera's homography removed (camera.py).

Deviation for speed: the release runs Farneback's coarse-to-fine scheme once and keeps the flow
of every pyramid level; here the full-resolution flow is area-resampled to each scale. When
the camera moves under `rewarp_px`, the compensated flow is the exact transform of the flow
instead of a second Farneback run on the warped frame.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Iterable

import cv2
import numpy as np

from miburi.errors import MiburiError

from . import camera
from .descriptors import DIMS, FRAME_WIDTH, NAMES, NT, PATCH, finish, frame_descriptors, frame_integrals

FEATURES = ("traj",) + NAMES
INFO_COLUMNS = ("frame", "mean_x", "mean_y", "std_x", "std_y", "length", "scale")


@dataclass(frozen=True)
class IDTParams:
    track_length: int = 15  # L, frames
    step: int = 5  # W, dense sampling stride in px at each scale
    scales: int = 8
    scale_stride: float = math.sqrt(2)
    quality: float = 0.001  # homogeneous-area threshold, fraction of the frame's max eigenvalue
    min_std: float = math.sqrt(3)  # static: position std under this in x and y (px)
    max_std: float = 50.0  # random: std over this in x or y
    max_step: float = 20.0  # erratic: a step longer than this ...
    erratic: float = 0.7  # ... and than this fraction of the trajectory's length
    min_camera_flow: float = 1.0  # camera motion: compensated steps never exceed this (px)
    stabilize: bool = True  # False: plain dense trajectories (no homography)
    rewarp_px: float = 1.0  # camera shift (px at a corner) above which flow is recomputed

    def to_dict(self) -> dict:
        return asdict(self)


def pyramid(width: int, height: int, params: IDTParams) -> list[tuple[float, tuple[int, int]]]:
    """(scale factor, (w, h)) per level; levels whose short side drops under PATCH are skipped."""
    if min(width, height) < PATCH:
        raise MiburiError(f"iDT needs frames of at least {PATCH}x{PATCH} px, got {width}x{height}")
    n, side = 0, float(min(width, height))
    while side >= PATCH:
        side /= params.scale_stride
        n += 1
    n = max(1, min(params.scales, n))
    return [(params.scale_stride ** i, (round(width / params.scale_stride ** i), round(height / params.scale_stride ** i)))
            for i in range(n)]


def farneback(prev: np.ndarray, cur: np.ndarray, levels: int, stride: float) -> np.ndarray:
    # the release's settings: polynomial size 7, sigma 1.5, window 10, 2 iterations, sqrt(2) pyramid
    return cv2.calcOpticalFlowFarneback(prev, cur, None, 1.0 / stride, levels, 10, 2, 7, 1.5, 0)


def dense_sample(grey: np.ndarray, occupied_pts: np.ndarray, *, step: int, quality: float) -> np.ndarray:
    """Cell centres of a `step` grid that are textured enough and hold no trajectory."""
    h, w = grey.shape
    wc, hc = w // step, h // step
    eig = cv2.cornerMinEigenVal(grey, 3, ksize=3)
    thr = float(eig.max()) * quality
    taken = np.zeros((hc, wc), bool)
    if len(occupied_pts):
        x = np.floor(occupied_pts[:, 0]).astype(np.intp)
        y = np.floor(occupied_pts[:, 1]).astype(np.intp)
        m = (x >= 0) & (y >= 0) & (x < wc * step) & (y < hc * step)
        taken[y[m] // step, x[m] // step] = True
    ys, xs = np.mgrid[0:hc, 0:wc] * step + step // 2
    ok = ~taken & (eig[ys, xs] > thr)
    return np.stack([xs[ok], ys[ok]], axis=1).astype(np.float32)


def median_flow(flow: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """3x3 median of `flow` around integer positions (clamped at the border), per component."""
    h, w = flow.shape[:2]
    d = np.arange(-1, 2)
    yy = np.clip(y[:, None, None] + d[None, :, None], 0, h - 1)
    xx = np.clip(x[:, None, None] + d[None, None, :], 0, w - 1)
    return np.median(flow[yy, xx].reshape(len(x), 9, 2), axis=1).astype(np.float32)


class _Tracks:
    """Live trajectories of one scale as arrays, so a frame updates all of them at once."""

    def __init__(self, length: int):
        self.length = length
        self.pts = np.zeros((0, length + 1, 2), np.float32)
        self.disp = np.zeros((0, length, 2), np.float32)
        self.acc = np.zeros((0, NT, FRAME_WIDTH), np.float32)
        self.age = np.zeros(0, np.intp)

    def __len__(self) -> int:
        return len(self.age)

    def current(self) -> np.ndarray:
        return self.pts[np.arange(len(self)), self.age]

    def take(self, mask: np.ndarray) -> "_Tracks":
        out = _Tracks(self.length)
        out.pts, out.disp, out.acc, out.age = self.pts[mask], self.disp[mask], self.acc[mask], self.age[mask]
        return out

    def keep(self, mask: np.ndarray) -> None:
        self.pts, self.disp, self.acc, self.age = self.pts[mask], self.disp[mask], self.acc[mask], self.age[mask]

    def add(self, points: np.ndarray) -> None:
        n, L = len(points), self.length
        new = np.zeros((n, L + 1, 2), np.float32)
        new[:, 0] = points
        self.pts = np.concatenate([self.pts, new])
        self.disp = np.concatenate([self.disp, np.zeros((n, L, 2), np.float32)])
        self.acc = np.concatenate([self.acc, np.zeros((n, NT, FRAME_WIDTH), np.float32)])
        self.age = np.concatenate([self.age, np.zeros(n, np.intp)])


def _finalize(tr: _Tracks, scale: float, frame: int, params: IDTParams) -> dict[str, np.ndarray]:
    """Descriptors of trajectories that reached L frames and pass the pruning tests."""
    traj = tr.pts.astype(np.float64) * scale  # in pixels of the input frames
    disp = tr.disp.astype(np.float64) * scale
    mean, std = traj.mean(axis=1), traj.std(axis=1)
    steps = np.diff(traj, axis=1)
    mag = np.linalg.norm(steps, axis=2)
    length, longest = mag.sum(axis=1), mag.max(axis=1)
    ok = ~((std[:, 0] < params.min_std) & (std[:, 1] < params.min_std))
    ok &= (std[:, 0] <= params.max_std) & (std[:, 1] <= params.max_std)
    ok &= ~((longest > params.max_step) & (longest > params.erratic * length))
    if params.stabilize:  # the shape is the camera-compensated motion, as in the release
        dmag = np.linalg.norm(disp, axis=2)
        ok &= dmag.max(axis=1) > params.min_camera_flow
        shape = disp / np.maximum(dmag.sum(axis=1), 1e-12)[:, None, None]
    else:
        shape = steps / np.maximum(length, 1e-12)[:, None, None]
    n = int(ok.sum())
    out = finish(tr.acc[ok], params.track_length // NT)
    out["traj"] = shape[ok].reshape(n, 2 * params.track_length).astype(np.float32)
    out["info"] = np.column_stack([np.full(n, frame), mean[ok], std[ok], length[ok], np.full(n, scale)]).astype(np.float32)
    return out


def _grey(frame: np.ndarray) -> np.ndarray:
    if frame.ndim == 2:
        return np.ascontiguousarray(frame, dtype=np.uint8)
    return cv2.cvtColor(np.ascontiguousarray(frame, dtype=np.uint8), cv2.COLOR_RGB2GRAY)


def extract_trajectories(frames: Iterable[np.ndarray], params: IDTParams = IDTParams()) -> dict[str, np.ndarray]:
    """iDT of a clip: {"traj" (N,30), "hog" (N,96), "hof" (N,108), "mbhx"/"mbhy" (N,96),
    "info" (N,7) per INFO_COLUMNS}. `frames`: uint8 RGB (H,W,3) or grey (H,W), streamed."""
    L = params.track_length
    parts: list[dict[str, np.ndarray]] = []
    levels = tracks = prev_pyr = None
    for t, frame in enumerate(frames):
        grey = _grey(frame)
        if levels is None:
            levels = pyramid(grey.shape[1], grey.shape[0], params)
            tracks = [_Tracks(L) for _ in levels]
        elif grey.shape != prev_pyr[0].shape:
            raise MiburiError(f"frame {t} is {grey.shape[1]}x{grey.shape[0]}, earlier frames "
                              f"{prev_pyr[0].shape[1]}x{prev_pyr[0].shape[0]}")
        pyr = [grey]
        for _, size in levels[1:]:
            pyr.append(cv2.resize(pyr[-1], size, interpolation=cv2.INTER_LINEAR))
        if prev_pyr is not None:
            flow, comp = _flows(prev_pyr[0], grey, len(levels), params)
            for s, (scale, size) in enumerate(levels):
                f_s, c_s = flow, comp
                if s:
                    f_s = cv2.resize(flow, size, interpolation=cv2.INTER_AREA) / scale
                    c_s = f_s if comp is flow else cv2.resize(comp, size, interpolation=cv2.INTER_AREA) / scale
                done = _advance(tracks[s], prev_pyr[s], f_s, c_s)
                if done is not None:
                    parts.append(_finalize(done, scale, t, params))
        for s, tr in enumerate(tracks):
            tr.add(dense_sample(pyr[s], tr.current(), step=params.step, quality=params.quality))
        prev_pyr = pyr
    return _concat(parts, L)


def _flows(prev: np.ndarray, cur: np.ndarray, levels: int, params: IDTParams) -> tuple[np.ndarray, np.ndarray]:
    """(flow for tracking, camera-compensated flow for HOF/MBH and the camera test)."""
    flow = farneback(prev, cur, levels, params.scale_stride)
    if not params.stabilize:
        return flow, flow
    H, _ = camera.estimate_homography(prev, cur, flow)
    shift = camera.corner_shift(H, cur.shape[1], cur.shape[0])
    if shift == 0.0:
        return flow, flow
    if shift <= params.rewarp_px:
        return flow, camera.compensate_flow(flow, H)
    warped = camera.warp_to_previous(prev, cur, H)
    return flow, farneback(prev, warped, levels, params.scale_stride)


def _advance(tr: _Tracks, prev: np.ndarray, flow: np.ndarray, comp: np.ndarray) -> _Tracks | None:
    """Move one scale's trajectories a frame and describe them at their previous position;
    returns (and removes) those that reached L frames."""
    if not len(tr):
        return None
    h, w = prev.shape
    p = tr.current()
    xi = np.clip(np.rint(p[:, 0]).astype(np.intp), 0, w - 1)
    yi = np.clip(np.rint(p[:, 1]).astype(np.intp), 0, h - 1)
    new = p + median_flow(flow, xi, yi)
    inside = (new[:, 0] > 0) & (new[:, 0] < w) & (new[:, 1] > 0) & (new[:, 1] < h)
    if not inside.all():
        tr.keep(inside)
        p, xi, yi, new = p[inside], xi[inside], yi[inside], new[inside]
    if not len(tr):
        return None
    rows = np.arange(len(tr))
    tr.disp[rows, tr.age] = comp[yi, xi]
    desc = frame_descriptors(frame_integrals(prev, comp), p)
    cell = tr.age // (tr.length // NT)
    use = cell < NT  # an L not divisible by NT leaves the last frames out, as the release does
    tr.acc[rows[use], cell[use]] += desc[use]
    tr.pts[rows, tr.age + 1] = new
    tr.age += 1
    full = tr.age >= tr.length
    if not full.any():
        return None
    done = tr.take(full)
    tr.keep(~full)
    return done


def _concat(parts: list[dict[str, np.ndarray]], length: int) -> dict[str, np.ndarray]:
    out = {k: np.zeros((0, DIMS[k] if k != "traj" else 2 * length), np.float32) for k in FEATURES}
    out["info"] = np.zeros((0, len(INFO_COLUMNS)), np.float32)
    if parts:
        out = {k: np.concatenate([p[k] for p in parts]) for k in out}
    return out
