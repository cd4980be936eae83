"""The optical-flow cache TSN trains from, in TSN's own on-disk format.

``DIR/<clip_id>/flow_x_00001.jpg``, ``flow_y_00001.jpg`` ... one greyscale JPEG (quality 95)
per consecutive frame pair, ±20 px mapped linearly onto 0..255 as TSN's dense_flow does, so
caches from the original tools and from here are interchangeable; or ``flow.npy`` (T-1,2,H,W)
float16 where the 0.157 px quantisation step matters (uint8 (T-1,3,H,W) for TSN's RGB
stream: the frames themselves). ``.done`` (JSON) is written last and
atomically: a clip without it is incomplete and is never read.

Round-trip error: npy float16 is within 1e-2 px for |flow| < 20 (float16 has 11 bits). JPEG
is within half a quantisation step (20/255 px) before compression; JPEG at quality 95 adds up
to about one grey level on smooth fields, so the honest bound is ~1.5 steps (60/255 = 0.24 px)
and is what tests assert; values beyond ±20 px are clipped.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np

from miburi.errors import DataError
from miburi.utils.atomic import atomic_path, atomic_write_text

BOUND = 20.0
JPEG_QUALITY = 95
DONE = ".done"
NPY = "flow.npy"
FORMATS = ("jpg", "npy")


def quantize(flow: np.ndarray) -> np.ndarray:
    """Pixels -> uint8: round((f + 20) * 255 / 40), clipped."""
    return np.clip(np.round((np.asarray(flow, np.float32) + BOUND) * (255.0 / (2 * BOUND))), 0, 255).astype(np.uint8)


def dequantize(values: np.ndarray) -> np.ndarray:
    """uint8 -> pixels: v * 40 / 255 - 20."""
    return np.asarray(values, np.float32) * np.float32(2 * BOUND / 255.0) - np.float32(BOUND)


def jpg_name(axis: str, index: int) -> str:
    """File of pair `index` (0-based) for axis 'x' or 'y'; TSN numbers from 1."""
    return f"flow_{axis}_{index + 1:05d}.jpg"


def clip_dir(out: str | os.PathLike, clip_id: str) -> Path:
    return Path(out) / clip_id


def read_marker(path: str | os.PathLike) -> dict | None:
    """The clip's `.done` record, or None while the clip is incomplete."""
    p = Path(path) / DONE
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        raise DataError(f"{p}: unreadable done marker ({exc})") from None


def clear_clip(path: str | os.PathLike) -> None:
    """Remove a previous attempt's outputs, so a rerun never mixes two extractions."""
    d = Path(path)
    if not d.is_dir():
        return
    for f in d.iterdir():
        if f.name == DONE or f.name == NPY or (f.name.startswith("flow_") and f.suffix == ".jpg"):
            f.unlink()


class ClipWriter:
    """Writes one clip's flow in batches; `finish` makes it visible to readers."""

    def __init__(self, path: str | os.PathLike, fmt: str = "jpg", *, dtype=np.float16) -> None:
        if fmt not in FORMATS:
            raise DataError(f"flow cache format must be {' or '.join(FORMATS)}, got {fmt!r}")
        self.path, self.fmt, self.count, self.dtype = Path(path), fmt, 0, dtype
        self._chunks: list[np.ndarray] = []
        clear_clip(self.path)
        self.path.mkdir(parents=True, exist_ok=True)

    def write(self, flows: np.ndarray) -> None:
        """flows: (N,2,H,W) float pixels, the next N pairs."""
        if self.fmt == "npy":
            self._chunks.append(np.asarray(np.round(flows) if self.dtype == np.uint8 else flows, self.dtype))
        else:
            q = quantize(flows)
            params = [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY]
            for i in range(q.shape[0]):
                for a, axis in enumerate("xy"):
                    f = self.path / jpg_name(axis, self.count + i)
                    if not cv2.imwrite(str(f), q[i, a], params):
                        raise DataError(f"{f}: cannot write JPEG")
        self.count += int(flows.shape[0])

    def finish(self, marker: dict) -> dict:
        if self.fmt == "npy":
            with atomic_path(self.path / NPY) as tmp:
                np.save(tmp, np.concatenate(self._chunks) if self._chunks else np.zeros((0, 2, 1, 1), self.dtype))
            self._chunks = []
        record = dict(marker, format=self.fmt, pairs=self.count, bound=BOUND)
        atomic_write_text(self.path / DONE, json.dumps(record, indent=1, sort_keys=True) + "\n")
        return record


def _resolve(path: str | os.PathLike, clip_id: str | None) -> tuple[Path, dict]:
    d = Path(path) if clip_id is None else clip_dir(path, clip_id)
    marker = read_marker(d)
    if marker is None:
        raise DataError(f"{d}: no extracted flow (no {DONE} marker; run `miburi gesture extract-flow`)")
    return d, marker


def _read_jpg(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise DataError(f"{path}: missing or unreadable flow image")
    return img


def _pairs(d: Path, marker: dict, indices: Sequence[int]) -> np.ndarray:
    """Flow of the given pair indices as float32 (N,2,H,W)."""
    if marker.get("format") == "npy":
        try:
            arr = np.load(d / NPY, mmap_mode="r")
        except (OSError, ValueError) as exc:
            raise DataError(f"{d / NPY}: unreadable flow array ({exc})") from None
        return np.asarray(arr[list(indices)], np.float32)
    out = [np.stack([_read_jpg(d / jpg_name(axis, i)) for axis in "xy"]) for i in indices]
    return dequantize(np.stack(out))


def read_flow_cache(path: str | os.PathLike, clip_id: str | None = None) -> np.ndarray:
    """All of a clip's flow as float32 (T-1,2,H,W) pixels; `path` is the clip folder, or the
    cache folder when `clip_id` is given."""
    d, marker = _resolve(path, clip_id)
    if marker.get("format") == "npy":
        try:
            return np.load(d / NPY).astype(np.float32)
        except (OSError, ValueError) as exc:
            raise DataError(f"{d / NPY}: unreadable flow array ({exc})") from None
    return _pairs(d, marker, range(int(marker["pairs"])))


def flow_length(path: str | os.PathLike, clip_id: str | None = None) -> int:
    """Number of flow fields (frame pairs) of an extracted clip, for segment sampling."""
    return int(_resolve(path, clip_id)[1]["pairs"])


def read_flow_stack(path: str | os.PathLike, start: int, *, length: int = 5, clip_id: str | None = None) -> np.ndarray:
    """TSN's input snippet: `length` consecutive fields from pair `start` (0-based) as float32
    (2*length, H, W), channels x1,y1,x2,y2,...; indices past the end repeat the last field."""
    d, marker = _resolve(path, clip_id)
    n = int(marker["pairs"])
    if n == 0:
        raise DataError(f"{d}: clip has no flow fields")
    idx = [min(max(int(start) + k, 0), n - 1) for k in range(length)]
    flows = _pairs(d, marker, idx)  # (L,2,H,W)
    return flows.reshape(-1, *flows.shape[2:])


def read_flow_stacks(path: str | os.PathLike, starts: Sequence[int], *, length: int = 5,
                     clip_id: str | None = None) -> np.ndarray:
    """Several snippets (one per TSN segment) as float32 (K, 2*length, H, W); the clip's marker
    and array are opened once for all of them."""
    d, marker = _resolve(path, clip_id)
    n = int(marker["pairs"])
    if n == 0:
        raise DataError(f"{d}: clip has no flow fields")
    idx = np.clip(np.asarray(starts, np.int64)[:, None] + np.arange(length)[None, :], 0, n - 1)
    flows = _pairs(d, marker, idx.ravel())  # (K*L, 2, H, W)
    return flows.reshape(len(idx), -1, *flows.shape[2:])
