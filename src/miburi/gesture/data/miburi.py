"""MIBURI-layout recordings (real or generated), split by the paper's protocol.

annotations.csv is the record of truth when present (it carries fps and the gesture's frame
range); a fresh folder of recordings without it is still usable by scanning
``videos/<gesture>/u<UU>_r<R>.<ext>``. Either way a folder named after no known gesture is an
error rather than a silently ignored class.
"""

from __future__ import annotations

import os
from dataclasses import asdict
from pathlib import Path

from miburi.errors import DataError, MiburiError
from miburi.gesture.layout import (
    ANNOTATIONS,
    CLASSES,
    GESTURES,
    NEGATIVE,
    TEST_REPS,
    ClipId,
    check_gesture,
    read_annotations,
    scan_videos,
    split_of,
)

from .base import GestureDataset, VideoItem, require_dir

SPLITS = ("train", "test", "all")


def _check_folders(root: Path) -> None:
    vdir = root / "videos"
    if vdir.is_dir():
        for d in sorted(p for p in vdir.iterdir() if p.is_dir()):
            check_gesture(d.name, where=str(d))


def _clips(root: Path) -> tuple[list[tuple[ClipId, Path]], dict[str, dict]]:
    if (root / ANNOTATIONS).is_file():
        rows = read_annotations(root)
        out, meta = [], {}
        for r in rows:
            path = root / r.path
            if not path.is_file():
                raise DataError(f"{path}: listed in {root / ANNOTATIONS} but missing")
            out.append((r.clip, path))
            meta[str(r.clip)] = asdict(r)
        return out, meta
    return scan_videos(root), {}


def load_miburi(root: str | os.PathLike, split: str = "all", *, test_reps=TEST_REPS) -> GestureDataset:
    """Videos of `split` ('train' = repetitions 1-3, 'test' = repetition 4, or 'all')."""
    if split not in SPLITS:
        raise MiburiError(f"MIBURI split must be one of {', '.join(SPLITS)}, got {split!r}")
    root = require_dir(Path(root), "a MIBURI root (videos/ and annotations.csv)")
    _check_folders(root)
    clips, meta = _clips(root)
    if not clips:
        raise DataError(f"{root}: no videos found under videos/<gesture>/")
    seen: dict[str, Path] = {}
    for clip, path in clips:
        if str(clip) in seen:
            raise DataError(f"{path}: clip {clip} appears twice (also {seen[str(clip)]})")
        seen[str(clip)] = path
    classes = list(GESTURES) + ([NEGATIVE] if any(c.gesture == NEGATIVE for c, _ in clips) else [])
    chosen = [(c, p) for c, p in clips if split == "all" or split_of(c.rep, test_reps=test_reps) == split]
    if not chosen:
        raise DataError(f"{root}: no {split} videos (test = repetitions {', '.join(map(str, test_reps))})")
    items = [VideoItem(p, classes.index(c.gesture), str(c)) for c, p in
             sorted(chosen, key=lambda cp: (CLASSES.index(cp[0].gesture), cp[0].user, cp[0].rep))]
    return GestureDataset(f"miburi:{root}:{split}", classes, items,
                          {i.clip_id: meta[i.clip_id] for i in items if i.clip_id in meta})
