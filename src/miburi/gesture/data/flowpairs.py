"""A generated gesture set as a flow data set: ``gestures:ROOT[:train|test|all]`` (default test).

How good is a flow method *on the gestures themselves*? Chairs EPE says little about thin moving
limbs on a still room; the generator's exact flow does. Samples are frame pairs of the clips'
videos (decoded as the recogniser decodes them) with the exact flow and a "person" mask (the
gesturing body), so `miburi flow eval` reports EPE over the frame and over the person. One pair in
`stride` (default 10) is taken: neighbouring pairs are near-duplicates.

The kind is registered into `miburi.flow.data`'s spec by importing this module (the CLI does),
so the flow layer never imports the gesture layer.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from miburi.errors import DataError, MiburiError
from miburi.flow.data.base import to_chw
from miburi.gesture.layout import parse_clip_id
from miburi.gesture.synth.gt import GroundTruth, gt_path, resize_flow
from miburi.utils.spec import Kind

from .miburi import SPLITS, load_miburi
from .video import read_video

STRIDE = 10


class GesturePairs(Dataset):
    """(img1, img2, flow, valid) of every `stride`-th frame pair of a generated set's clips."""

    def __init__(self, root: str | Path, split: str = "test", *, stride: int = STRIDE) -> None:
        if stride < 1:
            raise MiburiError(f"stride must be >= 1, got {stride}")
        self.root, self.split, self.stride = Path(root), split, stride
        data = load_miburi(self.root, split)
        self.clips, self.samples, self.names = [], [], []
        for it in data.items:
            path = gt_path(self.root, parse_clip_id(it.clip_id))
            if not path.is_file():
                raise MiburiError(f"{path}: no exact flow for {it.clip_id} (a `miburi data gestures` set has one per clip)")
            pairs = GroundTruth.of(self.root, it.clip_id).frames - 1
            k = len(self.clips)
            self.clips.append(it)
            for t in range(0, pairs, stride):
                self.samples.append((k, t))
                self.names.append(f"{it.clip_id}#{t}")
        if not self.samples:
            raise MiburiError(f"{self.root}: no frame pairs in split {split!r}")
        self._frames: tuple[int, np.ndarray] | None = None  # the last decoded clip: pairs come in clip order
        self._flow: tuple[int, np.ndarray] | None = None  # the last sample's exact flow, for masks(i) after self[i]
        self._pairs_path: Path | None = None  # the pair cache, once prepare_random_access() has made it
        self._pairs: np.ndarray | None = None

    def prepare_random_access(self, *, progress: bool = True, cache_dir: Path | None = None) -> None:
        """Before pairs are drawn at random (training): decode them once into the pair cache
        (`paircache`), CACHE_DIR/pairs-SPLIT-sSTRIDE.npy (default ROOT/cache); without it every
        draw decodes its clip."""
        from .paircache import build_pairs

        path = (cache_dir or self.root / "cache") / f"pairs-{self.split}-s{self.stride}.npy"
        self._pairs_path = build_pairs(path, [c.path for c in self.clips], self.samples, progress=progress)

    def __getstate__(self) -> dict:  # loader processes map the cache themselves
        return {**self.__dict__, "_pairs": None, "_frames": None}

    def _cache(self) -> np.ndarray | None:
        """The pair cache, memory-mapped on first use in each process; None without one."""
        if self._pairs is None and self._pairs_path is not None:
            self._pairs = np.load(self._pairs_path, mmap_mode="r")
        return self._pairs

    def __len__(self) -> int:
        return len(self.samples)

    def _clip_frames(self, k: int) -> np.ndarray:
        if self._frames is None or self._frames[0] != k:
            self._frames = (k, read_video(self.clips[k].path))
        return self._frames[1]

    def _gt(self, index: int):
        k, t = self.samples[index]
        return GroundTruth.of(self.root, self.clips[k].clip_id), t + 1  # the ground truth counts frames from 1

    def load(self, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """uint8 (H,W,3) x2, float32 (H,W,2) in pixels of the video, bool (H,W) valid (all)."""
        index %= len(self)
        cache = self._cache()
        if cache is not None:
            img1, img2 = np.asarray(cache[index])
        else:
            k, t = self.samples[index]
            frames = self._clip_frames(k)
            if t + 1 >= len(frames):
                raise DataError(f"{self.clips[k].path}: {len(frames)} frames decoded, the ground truth has more")
            img1, img2 = frames[t], frames[t + 1]
        flow = self._exact_flow(index, img1.shape[1], img1.shape[0])
        return img1, img2, flow, np.ones(flow.shape[:2], bool)

    def _exact_flow(self, index: int, w: int, h: int) -> np.ndarray:
        if self._flow is None or self._flow[0] != index:
            gt, frame = self._gt(index)
            self._flow = (index, resize_flow(gt.flow(frame), (w, h)))
        return self._flow[1]

    def __getitem__(self, index: int):
        if not -len(self) <= index < len(self):
            raise IndexError(index)
        img1, img2, flow, valid = self.load(index)
        flow_t = torch.from_numpy(np.ascontiguousarray(flow.transpose(2, 0, 1)))
        return to_chw(img1), to_chw(img2), flow_t, torch.from_numpy(valid.astype(np.float32))

    def masks(self, index: int, *, boundary: bool = True) -> dict[str, np.ndarray]:
        from miburi.flow.data.masks import motion_boundary_mask

        gt, frame = self._gt(index % len(self))
        k, _ = self.samples[index % len(self)]
        cache = self._cache()
        h, w = cache.shape[2:4] if cache is not None else self._clip_frames(k).shape[1:3]
        person = gt.person_mask(frame)
        if person.shape != (h, w):
            person = cv2.resize(person.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST).astype(bool)
        out = {"person": person}
        if boundary:
            out["boundary"] = motion_boundary_mask(self._exact_flow(index % len(self), w, h), valid=np.ones((h, w), bool))
        return out


# `gestures:ROOT[:split]` in flow specs; registered by the CLI (`miburi.cli.flow.with_gesture_data`)
KIND = Kind("gestures", lambda root, split: GesturePairs(root, split=split), SPLITS, "test",
            help="gestures:ROOT[:train|test|all] (a generated gesture set's frame pairs)")
