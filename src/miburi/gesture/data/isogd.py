"""ChaLearn LAP IsoGD (the paper's "ChaLearn IGR"), read from its official list files.

Published layout::

    ROOT/IsoGD_phase_1/{train,valid}/NNN/{M,K}_xxxxx.avi   (+ train_list.txt, valid_list.txt)
    ROOT/IsoGD_phase_2/test/NNN/{M,K}_xxxxx.avi            (+ test_list.txt)

List lines read ``train/118/M_23561.avi train/118/K_23561.avi 102``: RGB video, depth video,
label 1..249 (stored 0..248). Only RGB (M_) is used, as in the paper. Released lists without
labels (the original valid/test lists) load with label -1. The list files are the protocol, so
a line that does not parse stops loading with its file, line number and text.
"""

from __future__ import annotations

import os
from pathlib import Path

from miburi.errors import DataError, MiburiError

from .base import DirCache, GestureDataset, VideoItem, read_lines, require_dir

SPLITS = ("train", "valid", "test")
NUM_CLASSES = 249
CLASSES = [str(i) for i in range(1, NUM_CLASSES + 1)]  # IsoGD publishes label numbers, no names
PHASES = ("IsoGD_phase_2", "IsoGD_phase_1")  # phase 2 re-released the valid list with labels
_FORMAT = "expected 'train/NNN/M_xxxxx.avi train/NNN/K_xxxxx.avi LABEL'"


def find_list(root: Path, split: str) -> Path:
    name = f"{split}_list.txt"
    candidates = [root / name] + [root / ph / name for ph in PHASES]
    for c in candidates:
        if c.is_file():
            return c
    raise DataError(f"{root}: no {name} (looked in {', '.join(str(c.parent) for c in candidates)})")


def parse_list_line(line: str, *, where: str) -> tuple[str, int] | None:
    """(RGB video path as listed, 0-based label or -1) or None for a blank line."""
    parts = line.split()
    if not parts or parts[0].startswith("#"):
        return None
    label = -1
    if parts[-1].isdigit():
        label = int(parts.pop()) - 1
        if not 0 <= label < NUM_CLASSES:
            raise MiburiError(f"{where}: label {label + 1} outside 1..{NUM_CLASSES} in {line.strip()!r}")
    rgb = [p for p in parts if os.path.basename(p.replace("\\", "/")).startswith("M_")]
    if not 1 <= len(parts) <= 2 or len(rgb) != 1:
        raise MiburiError(f"{where}: cannot parse {line.strip()!r} ({_FORMAT})")
    return rgb[0].replace("\\", "/"), label


def load_isogd(root: str | os.PathLike, split: str, *, list_file: str | os.PathLike | None = None) -> GestureDataset:
    """RGB videos of an IsoGD split, in list order."""
    if split not in SPLITS:
        raise MiburiError(f"IsoGD split must be one of {', '.join(SPLITS)}, got {split!r}")
    root = require_dir(Path(root), "an IsoGD root (IsoGD_phase_1/, IsoGD_phase_2/)")
    lst = Path(list_file) if list_file is not None else find_list(root, split)
    bases = [lst.parent, root] + [root / ph for ph in PHASES]
    cache = DirCache()
    items: list[VideoItem] = []
    seen: set[str] = set()
    for n, line in enumerate(read_lines(lst), start=1):
        parsed = parse_list_line(line, where=f"{lst}:{n}")
        if parsed is None:
            continue
        rel, label = parsed
        path = next((b / rel for b in bases if cache.exists(b / rel)), None)
        if path is None:
            raise DataError(f"{lst}:{n}: video {rel} not found under {root}")
        clip = os.path.splitext(rel)[0]
        if clip in seen:
            raise DataError(f"{lst}:{n}: {rel} listed twice")
        seen.add(clip)
        items.append(VideoItem(path, label, clip))
    if not items:
        raise DataError(f"{lst}: lists no videos")
    return GestureDataset(f"isogd:{root}:{split}", list(CLASSES), items)
