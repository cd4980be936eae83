"""MIBURI-layout recordings (real or generated), split by the paper's protocol.

annotations.csv is the record of truth when present (it carries fps and the gesture's frame
range); a fresh folder of recordings without it is still usable by scanning
``videos/<gesture>/u<UU>_r<R>.<ext>``. Classes are the set's own (layout.vocabulary: the order
of classInd.txt when present), so a team's vocabulary loads as the paper's does; a folder whose
name cannot be a class is an error rather than a silently ignored one.
"""

from __future__ import annotations

import os
from dataclasses import asdict
from pathlib import Path

from miburi.errors import DataError, MiburiError
from miburi.gesture.layout import (
    ANNOTATIONS,
    TEST_REPS,
    ClipId,
    check_gesture,
    listed_classes,
    read_annotations,
    scan_videos,
    split_of,
    vocabulary,
)

from .base import GestureDataset, VideoItem, require_dir

SPLITS = ("train", "test", "all")
BY_USERS = "@users="  # 'test@users=3,4': the people held out; 'train@users=3,4': everyone else


def parse_split(option: str) -> tuple[str, tuple[int, ...] | None]:
    """'train'|'test'|'all' (the paper's repetition protocol) or 'train|test@users=U,...'
    (leave-people-out: the listed people test, the others train) -> (split, held-out users)."""
    split, at, users = option.partition(BY_USERS)
    if not at:
        if option not in SPLITS:
            raise MiburiError(f"MIBURI split must be one of {', '.join(SPLITS)} or train|test{BY_USERS}U,..., "
                              f"got {option!r}")
        return option, None
    if split not in ("train", "test"):
        raise MiburiError(f"MIBURI split {option!r}: train{BY_USERS}... or test{BY_USERS}..., not {split!r}")
    try:
        held = tuple(sorted({int(u) for u in users.split(",")}))
    except ValueError:
        raise MiburiError(f"MIBURI split {option!r}: users are numbers, e.g. test{BY_USERS}3,4") from None
    if not held or min(held) < 1:
        raise MiburiError(f"MIBURI split {option!r}: users are numbers >= 1, e.g. test{BY_USERS}3,4")
    return split, held


def is_split(option: str) -> bool:
    """Looks like a split (a malformed users list is then `parse_split`'s error to explain)."""
    return option in SPLITS or BY_USERS in option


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
    """Videos of `split`: 'train' = repetitions 1-3, 'test' = repetition 4, 'all'; or, to know how
    a model does on a person it has not seen, 'test@users=3,4' = those people's clips and
    'train@users=3,4' = everyone else's."""
    split_name, held = parse_split(split)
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
    classes = vocabulary({c.gesture for c, _ in clips}, listed=listed_classes(root))
    if held is None:
        chosen = [(c, p) for c, p in clips if split == "all" or split_of(c.rep, test_reps=test_reps) == split]
        rule = f"test = repetitions {', '.join(map(str, test_reps))}"
    else:
        users = sorted({c.user for c, _ in clips})
        unknown = [u for u in held if u not in users]
        if unknown:
            raise DataError(f"{root}: no clips of user(s) {', '.join(map(str, unknown))} (it has {', '.join(map(str, users))})")
        chosen = [(c, p) for c, p in clips if (c.user in held) == (split_name == "test")]
        rule = f"test = users {', '.join(map(str, held))}"
    if not chosen:
        raise DataError(f"{root}: no {split} videos ({rule})")
    items = [VideoItem(p, classes.index(c.gesture), str(c)) for c, p in
             sorted(chosen, key=lambda cp: (classes.index(cp[0].gesture), cp[0].user, cp[0].rep))]
    return GestureDataset(f"miburi:{root}:{split}", classes, items,
                          {i.clip_id: meta[i.clip_id] for i in items if i.clip_id in meta})
