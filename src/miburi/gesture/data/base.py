"""The common shape of every gesture data set: an index of videos, no pixels.

A data set only lists (video, label, clip id) when built, so a wrong root fails at once and
600 or 47,000 videos cost nothing until used; decoding lives in `video.py` so TSN training and
flow extraction can stream frames their own way. Clip ids double as flow-cache folder names,
so they are relative paths without extension, unique within a data set.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from miburi.errors import DataError, MiburiError


class VideoItem(NamedTuple):
    path: Path
    label: int  # 0-based index into the data set's `classes`; -1 where a list gives no label
    clip_id: str


@dataclass
class GestureDataset:
    name: str  # the spec it came from, for messages and logs
    classes: list[str]
    items: list[VideoItem]
    meta: dict[str, dict] = field(default_factory=dict)  # clip id -> loader-specific extras

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, index: int) -> VideoItem:
        return self.items[index]

    def __repr__(self) -> str:
        return f"GestureDataset({self.name!r}, {len(self.classes)} classes, {len(self.items)} videos)"

    def every(self, k: int | None) -> "GestureDataset":
        """Every k-th video (all when None or 1): a spread subset, every class and person in it,
        where `head` would take one class's clips."""
        if k is None or int(k) == 1:
            return self
        if int(k) < 1:
            raise ValueError(f"every: k must be >= 1, got {k}")
        items = self.items[:: int(k)]
        meta = {i.clip_id: self.meta[i.clip_id] for i in items if i.clip_id in self.meta}
        return GestureDataset(f"{self.name} (every {int(k)}th)", self.classes, items, meta)

    def head(self, limit: int | None) -> "GestureDataset":
        """The first `limit` videos (all when None), for quick runs."""
        if limit is None:
            return self
        items = self.items[: max(0, int(limit))]
        meta = {i.clip_id: self.meta[i.clip_id] for i in items if i.clip_id in self.meta}
        return GestureDataset(self.name, self.classes, items, meta)


class DirCache:
    """File names per directory, listed once: existence checks on 47k videos in a few calls."""

    def __init__(self) -> None:
        self._dirs: dict[Path, set[str]] = {}

    def exists(self, path: Path) -> bool:
        d = path.parent
        if d not in self._dirs:
            try:
                self._dirs[d] = set(os.listdir(d))
            except OSError:
                self._dirs[d] = set()
        return path.name in self._dirs[d]


def require_dir(path: Path, what: str) -> Path:
    if not path.is_dir():
        raise MiburiError(f"{path}: expected {what} (directory not found)")
    return path


def read_lines(path: Path) -> list[str]:
    try:
        return path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise DataError(f"{path}: not a UTF-8 text file") from None
