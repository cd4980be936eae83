"""The common shape of every flow data set: samples as file paths, tensors on access.

A data set only indexes files when built (so a wrong root fails at once, naming what was
expected) and reads a sample when asked (so 22k pairs cost nothing until used). Every loader
returns the same four tensors, so training and evaluation never care where data came from.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from miburi.errors import DataError, MiburiError
from miburi.flow.io import read_flow, read_image, read_kitti_flow

Sample = tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]


@dataclass(frozen=True)
class PairFiles:
    """One sample's files. `masks` maps a mask name to (path, how to turn the PNG into bool)."""

    name: str
    img1: Path
    img2: Path
    flow: Path
    masks: dict[str, tuple[Path, str]] = field(default_factory=dict)


def require_dir(path: Path, what: str) -> Path:
    if not path.is_dir():
        raise MiburiError(f"{path}: expected {what} (directory not found)")
    return path


def list_dir(path: Path) -> set[str]:
    """File names in a directory in one system call, for cheap existence checks on 20k files."""
    try:
        return set(os.listdir(path))
    except OSError as e:
        raise MiburiError(f"{path}: cannot list directory ({e.strerror or e})") from None


def read_mask(path: Path) -> np.ndarray:
    """A mask PNG (grey or RGB, 0/255) as bool (H,W): white is True."""
    return read_image(path)[..., 0] > 127


def _shapes_agree(files: PairFiles, img1, img2, flow) -> None:
    if img2.shape != img1.shape:
        raise DataError(f"{files.img2}: size {img2.shape[1]}x{img2.shape[0]} differs from "
                        f"{files.img1} ({img1.shape[1]}x{img1.shape[0]})")
    if flow.shape[:2] != img1.shape[:2]:
        raise DataError(f"{files.flow}: flow size {flow.shape[1]}x{flow.shape[0]} differs from "
                        f"its image {files.img1} ({img1.shape[1]}x{img1.shape[0]})")


class FlowDataset(Dataset):
    """Samples (img1, img2, flow, valid): img float32 (3,H,W) in [0,1], flow float32 (2,H,W)
    in pixels, valid float32 (H,W) in {0,1}. `names[i]` names sample i; `masks(i)` gives
    evaluation masks (bool (H,W) numpy: "occ", "person", "boundary", ...)."""

    def __init__(self, samples: list[PairFiles], *, root: Path, what: str):
        if not samples:
            raise MiburiError(f"{root}: no samples found (expected {what})")
        self.samples = samples
        self.names = [s.name for s in samples]
        self.root = root
        self._last: tuple[int, np.ndarray, np.ndarray] | None = None  # masks(i) after self[i]

    def __len__(self) -> int:
        return len(self.samples)

    def _ground_truth(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """(flow, valid) of sample `index`; the last one read is kept for `masks(index)`."""
        if self._last is not None and self._last[0] == index:
            return self._last[1], self._last[2]
        files = self.samples[index]
        flow, valid = read_flow(files.flow)
        self._last = (index, flow, valid)
        return flow, valid

    def load(self, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Sample `index` as numpy: uint8 (H,W,3) x2, float32 (H,W,2), bool (H,W).

        flow and valid are the arrays `masks(index)` reuses: copy them before editing in place.
        """
        files = self.samples[index]
        img1, img2 = read_image(files.img1), read_image(files.img2)
        flow, valid = self._ground_truth(index)
        _shapes_agree(files, img1, img2, flow)
        return img1, img2, flow, valid

    def __getitem__(self, index: int) -> Sample:
        if not -len(self) <= index < len(self):
            raise IndexError(index)
        img1, img2, flow, valid = self.load(index % len(self))
        flow_t = torch.from_numpy(np.ascontiguousarray(flow.transpose(2, 0, 1)))
        return to_chw(img1), to_chw(img2), flow_t, torch.from_numpy(valid.astype(np.float32))

    def masks(self, index: int, *, boundary: bool = True) -> dict[str, np.ndarray]:
        """Evaluation masks of sample `index` (bool (H,W)); "boundary" is derived from the GT."""
        from miburi.flow.data.masks import motion_boundary_mask

        index %= len(self)
        flow, valid = self._ground_truth(index)
        out = {key: self._read_mask(path, kind, flow, valid)
               for key, (path, kind) in self.samples[index].masks.items()}
        if boundary:
            out["boundary"] = motion_boundary_mask(flow, valid=valid)
        return out

    @staticmethod
    def _read_mask(path: Path, kind: str, flow: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """'white': True where the PNG is white. 'kitti_noc': `path` is KITTI's flow_noc, and
        the mask marks occluded pixels (valid in flow_occ, i.e. `valid`, but not in flow_noc)."""
        if kind == "kitti_noc":
            noc = read_kitti_flow(path)[1]
            mask = valid & ~noc if noc.shape == valid.shape else noc
        else:
            mask = read_mask(path)
        if mask.shape != flow.shape[:2]:
            raise DataError(f"{path}: mask size {mask.shape[1]}x{mask.shape[0]} differs from the "
                            f"flow ({flow.shape[1]}x{flow.shape[0]})")
        return mask


def to_chw(img: np.ndarray) -> torch.Tensor:
    """uint8 (H,W,3) -> float32 (3,H,W) in [0,1]."""
    return torch.from_numpy(np.ascontiguousarray(img.transpose(2, 0, 1))).float().div_(255.0)
