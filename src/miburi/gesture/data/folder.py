"""Any folder-per-class collection of videos: ``ROOT/<class>/**/<name>.<ext>``.

For gesture sets that follow no published layout (a robot lab's own recordings, a quick test).
Classes are the sorted sub-folder names, empty ones included, so a label index does not move
when a class receives its first video.
"""

from __future__ import annotations

import os
from pathlib import Path

from miburi.errors import DataError
from miburi.gesture.layout import VIDEO_EXTS

from .base import GestureDataset, VideoItem, require_dir


def _videos(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.suffix.lower() in VIDEO_EXTS
                  and p.is_file() and not any(part.startswith(".") for part in p.relative_to(folder).parts))


def load_folder(root: str | os.PathLike) -> GestureDataset:
    root = require_dir(Path(root), "a folder with one sub-folder per class")
    classes = sorted(d.name for d in root.iterdir() if d.is_dir() and not d.name.startswith("."))
    stray = [p for p in root.iterdir() if p.is_file() and p.suffix.lower() in VIDEO_EXTS]
    if stray:
        raise DataError(f"{stray[0]}: video outside a class folder (expected ROOT/<class>/<video>)")
    items: list[VideoItem] = []
    seen: dict[str, Path] = {}
    for label, name in enumerate(classes):
        for path in _videos(root / name):
            clip = path.relative_to(root).with_suffix("").as_posix()
            if clip in seen:
                raise DataError(f"{path}: same clip name as {seen[clip]} (clip ids ignore the extension)")
            seen[clip] = path
            items.append(VideoItem(path, label, clip))
    if not items:
        raise DataError(f"{root}: no videos ({', '.join(VIDEO_EXTS)}) in any class folder")
    return GestureDataset(f"folder:{root}", classes, items)
