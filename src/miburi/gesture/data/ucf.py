"""UCF101/TSN-style split lists: ``classInd.txt`` plus ``trainlist*.txt`` / ``testlist*.txt``.

TSN's own tooling reads data sets this way, and `layout.write_tsn_lists` writes MIBURI roots
this way, so one loader serves UCF101 itself and anything converted to its lists. Class names
are free text here (UCF101's are not gestures); list paths are relative to the video folder
(``ROOT/videos``, ``ROOT/UCF-101`` or ROOT). Lines may carry a 1-based label or not (UCF101's
testlists do not), in which case the class folder names it.
"""

from __future__ import annotations

import os
from pathlib import Path

from miburi.errors import DataError, MiburiError

from .base import DirCache, GestureDataset, VideoItem, read_lines, require_dir

LIST_DIRS = ("", "ucfTrainTestlist")
VIDEO_DIRS = ("videos", "UCF-101", "UCF101", "")


def _find(root: Path, names: list[str], what: str) -> Path:
    tried = [root / d / n for n in names for d in LIST_DIRS]
    for p in tried:
        if p.is_file():
            return p
    raise DataError(f"{root}: no {what} (looked for {', '.join(str(t.relative_to(root)) for t in tried)})")


def read_class_ind(path: Path) -> dict[str, int]:
    """classInd.txt -> {name: 1-based index}; any class names, unlike layout.read_class_index."""
    out: dict[str, int] = {}
    for n, line in enumerate(read_lines(path), start=1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) != 2 or not parts[0].isdigit():
            raise DataError(f"{path}:{n}: expected '<index> <class>', got {line.strip()!r}")
        if parts[1] in out:
            raise DataError(f"{path}:{n}: class {parts[1]!r} listed twice")
        out[parts[1]] = int(parts[0])
    if not out:
        raise DataError(f"{path}: lists no classes")
    return out


def resolve_list(root: Path, option: str) -> Path:
    """'train' / 'test' find the standard list; anything else is a list file (relative to ROOT)."""
    if option in ("train", "test"):
        return _find(root, [f"{option}list.txt", f"{option}list01.txt"], f"{option} list")
    p = Path(option)
    p = p if p.is_absolute() or p.is_file() else root / p
    if not p.is_file():
        raise DataError(f"{p}: list file not found")
    return p


def load_ucf(root: str | os.PathLike, split: str = "train") -> GestureDataset:
    """Videos named by a UCF101-style list (`split` = train, test, or a list file)."""
    root = require_dir(Path(root), "a UCF101-style root (classInd.txt, trainlist/testlist)")
    ind = read_class_ind(_find(root, ["classInd.txt"], "classInd.txt"))
    classes = [name for name, _ in sorted(ind.items(), key=lambda kv: kv[1])]
    position = {ind[name]: i for i, name in enumerate(classes)}
    lst = resolve_list(root, split)
    bases = [root / d for d in VIDEO_DIRS] + [lst.parent]
    cache = DirCache()
    items: list[VideoItem] = []
    seen: set[str] = set()
    for n, line in enumerate(read_lines(lst), start=1):
        parts = line.split()
        if not parts:
            continue
        where = f"{lst}:{n}"
        rel = parts[0].replace("\\", "/")
        folder = rel.split("/")[0] if "/" in rel else ""
        if len(parts) > 2 or (len(parts) == 2 and not parts[1].isdigit()):
            raise MiburiError(f"{where}: cannot parse {line.strip()!r} (expected '<class>/<video> [index]')")
        if len(parts) == 2:
            if int(parts[1]) not in position:
                raise MiburiError(f"{where}: class index {parts[1]} not in classInd.txt")
            label = position[int(parts[1])]
        elif folder in ind:
            label = position[ind[folder]]
        else:
            raise MiburiError(f"{where}: {rel!r} has no label and folder {folder!r} is not in classInd.txt")
        path = next((b / rel for b in bases if cache.exists(b / rel)), None)
        if path is None:
            raise DataError(f"{where}: video {rel} not found under {root}")
        clip = os.path.splitext(rel)[0]
        if clip in seen:
            raise DataError(f"{where}: {rel} listed twice")
        seen.add(clip)
        items.append(VideoItem(path, label, clip))
    if not items:
        raise DataError(f"{lst}: lists no videos")
    return GestureDataset(f"ucf:{root}:{split}", classes, items)
