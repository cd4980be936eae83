"""Exact ground truth of a generated clip, stored compactly, and the flow rebuilt from it.

``ROOT/gt/<gesture>/u<UU>_r<R>.npz`` (a plain zip of .npy members, written with fixed timestamps
so the same seed gives the same bytes) holds

- ``labels/NNNNNN``: (H, W) uint8 part label of every pixel of frame NNNNNN (1-based), deflated;
- ``label_ids``: (P,) uint8, the labels the clip uses (0 = background);
- ``affines``: (T, P, 2, 3) float64, label_ids[j]'s sprite-pixel -> world affine in frame t;
- ``camera``: (T, 2, 3) float64, the world -> image affine (camera shake) of frame t;
- ``person_labels``: labels that belong to the gesturing person (not the bag, not distractors);
- ``meta``: JSON (clip id, fps, size, part names per label, generator version).

For a pixel x with label p in frame N, with M = camera o affine,
flow(x) = M_{p,N+1}(M_{p,N}^{-1}(x)) - x: every layer is rigid/affine, so this is exact.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from functools import lru_cache
from pathlib import Path

import numpy as np

from miburi.errors import DataError, MiburiError
from miburi.gesture.layout import ClipId, parse_clip_id
from miburi.utils.atomic import atomic_path

_EPOCH = (1980, 1, 1, 0, 0, 0)


def gt_path(root: str | os.PathLike, clip: ClipId | str) -> Path:
    c = clip if isinstance(clip, ClipId) else parse_clip_id(clip)
    return Path(root) / "gt" / c.gesture / f"{c.stem}.npz"


def save_gt(path: str | os.PathLike, *, labels: np.ndarray, label_ids: np.ndarray, affines: np.ndarray,
            camera: np.ndarray, person_labels: np.ndarray, meta: dict, level: int = 6) -> None:
    """Write atomically; members in a fixed order with fixed dates (byte-reproducible)."""
    arrays = {"label_ids": np.asarray(label_ids, np.uint8), "affines": np.asarray(affines, np.float64),
              "camera": np.asarray(camera, np.float64), "person_labels": np.asarray(person_labels, np.uint8),
              "meta": np.frombuffer(json.dumps(meta, sort_keys=True).encode(), np.uint8)}
    with atomic_path(path) as tmp:
        with zipfile.ZipFile(tmp, "w") as zf:
            def put(name: str, arr: np.ndarray, compress: bool) -> None:
                info = zipfile.ZipInfo(name + ".npy", date_time=_EPOCH)
                info.compress_type = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
                info.external_attr = 0o644 << 16
                buf = io.BytesIO()
                np.lib.format.write_array(buf, np.ascontiguousarray(arr), allow_pickle=False)
                zf.writestr(info, buf.getvalue(), compresslevel=level if compress else None)

            for name, arr in arrays.items():
                put(name, arr, name == "affines")
            for t, lab in enumerate(labels, start=1):
                put(f"labels/{t:06d}", np.asarray(lab, np.uint8), True)


class GroundTruth:
    """One clip's ground truth, read lazily (a frame's label map is inflated only when asked)."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        if not self.path.is_file():
            raise DataError(f"{self.path}: no ground truth (generate the set with `miburi data gestures`)")
        try:
            self._npz = np.load(self.path, allow_pickle=False)
            self.label_ids = self._npz["label_ids"]
            self.affines = self._npz["affines"]
            self.camera = self._npz["camera"]
            self.person_labels = self._npz["person_labels"]
            self.meta = json.loads(self._npz["meta"].tobytes().decode())
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:  # EOFError: an empty file
            raise DataError(f"{self.path}: not a miburi ground-truth file ({type(exc).__name__}: {exc})") from None
        self.frames = int(self.affines.shape[0])
        self._lut = np.full(256, -1, np.int64)
        self._lut[self.label_ids] = np.arange(len(self.label_ids))

    @classmethod
    def of(cls, root: str | os.PathLike, clip: ClipId | str) -> "GroundTruth":
        p = gt_path(root, clip)
        if not p.is_file():
            return cls(p)  # raises the one-line error
        st = p.stat()
        return _cached(str(p), st.st_mtime_ns, st.st_size)

    def _check(self, frame: int, *, pair: bool) -> int:
        last = self.frames - 1 if pair else self.frames
        if not 1 <= int(frame) <= last:
            what = "flow N->N+1 needs 1 <= N <=" if pair else "frame must be in 1 .."
            raise MiburiError(f"{self.path}: frame {frame} out of range ({what} {last})")
        return int(frame)

    def labels(self, frame: int) -> np.ndarray:
        """(H, W) uint8 part labels of 1-based `frame`."""
        return self._npz[f"labels/{self._check(frame, pair=False):06d}"]

    def person_mask(self, frame: int) -> np.ndarray:
        return np.isin(self.labels(frame), self.person_labels)

    def flow(self, frame: int) -> np.ndarray:
        """(H, W, 2) float32 flow from 1-based frame N to N+1."""
        n = self._check(frame, pair=True)
        return flow_from_affines(self.labels(n), self._lut, self.affines[n - 1], self.affines[n],
                                 self.camera[n - 1], self.camera[n])


@lru_cache(maxsize=8)
def _cached(path: str, mtime_ns: int, size: int) -> GroundTruth:  # keyed on the file's version
    return GroundTruth(path)


def _h(m: np.ndarray) -> np.ndarray:
    out = np.zeros(m.shape[:-2] + (3, 3))
    out[..., :2, :] = m
    out[..., 2, 2] = 1
    return out


def flow_from_affines(labels: np.ndarray, lut: np.ndarray, aff_a: np.ndarray, aff_b: np.ndarray,
                      cam_a: np.ndarray, cam_b: np.ndarray) -> np.ndarray:
    """Per-pixel flow from the label map of frame a and each label's affines in frames a and b."""
    ma = _h(cam_a)[None] @ _h(aff_a)
    mb = _h(cam_b)[None] @ _h(aff_b)
    d = (mb @ np.linalg.inv(ma))[:, :2, :] - np.eye(3)[None, :2, :]  # (P, 2, 3)
    idx = lut[labels]
    if (idx < 0).any():
        raise DataError(f"label {int(labels[idx < 0][0])} has no affine in this ground truth")
    H, W = labels.shape
    ys, xs = np.mgrid[0:H, 0:W].astype(np.float64)
    flow = np.empty((H, W, 2), np.float32)
    for c in range(2):
        k = d[:, c, :][idx]  # (H, W, 3)
        flow[..., c] = k[..., 0] * xs + k[..., 1] * ys + k[..., 2]
    return flow


def non_occluded(labels_a: np.ndarray, labels_b: np.ndarray, flow: np.ndarray) -> np.ndarray:
    """Pixels of frame a still visible in frame b: the label at the (rounded) flow target matches."""
    H, W = labels_a.shape
    ys, xs = np.mgrid[0:H, 0:W]
    xt = np.rint(xs + flow[..., 0]).astype(np.int64)
    yt = np.rint(ys + flow[..., 1]).astype(np.int64)
    inside = (xt >= 0) & (xt < W) & (yt >= 0) & (yt < H)
    out = np.zeros((H, W), bool)
    out[inside] = labels_b[yt[inside], xt[inside]] == labels_a[inside]
    return out


def resize_flow(flow: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(H, W, 2) flow at `size` (W, H), its values rescaled: in pixels of the new size."""
    import cv2

    h0, w0 = flow.shape[:2]
    if (w0, h0) == tuple(size):
        return flow.astype(np.float32)
    small = cv2.resize(flow, tuple(size), interpolation=cv2.INTER_AREA)
    return (small * np.array([size[0] / w0, size[1] / h0], np.float32)).astype(np.float32)


def load_flow(root: str | os.PathLike, clip: ClipId | str, frame: int) -> np.ndarray:
    """Exact flow (H, W, 2) float32 from 1-based frame N to N+1 of a generated clip."""
    return GroundTruth.of(root, clip).flow(frame)


def load_person_mask(root: str | os.PathLike, clip: ClipId | str, frame: int) -> np.ndarray:
    """(H, W) bool: pixels of 1-based frame N showing the gesturing person's body."""
    return GroundTruth.of(root, clip).person_mask(frame)


def load_labels(root: str | os.PathLike, clip: ClipId | str, frame: int) -> np.ndarray:
    return GroundTruth.of(root, clip).labels(frame)
