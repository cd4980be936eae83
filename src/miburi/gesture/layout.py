"""The MIBURI folder layout, shared by real recordings and the synthetic generator.

MIBURI itself is not public, so the project fixes one layout that a user's own recordings and
`miburi data gestures` both follow; every gesture loader reads data through this module::

    ROOT/videos/<gesture>/u<UU>_r<R>.<ext>    one clip per (gesture, user, repetition)
    ROOT/annotations.csv                      one row per clip (ANNOTATION_COLUMNS)
    ROOT/classInd.txt, trainlist.txt, testlist.txt   UCF101/TSN-style lists (write_tsn_lists)

The paper's protocol: repetitions 1-3 of every user train, repetition 4 tests.

A class is any name of lowercase letters, digits and '-' (a team's own vocabulary); `none` is
the reserved no-command class. A set's class order is its classInd.txt when it has one, else the
paper's ten (then `none`) when every name is one of them, else the names sorted, `none` last.
"""

from __future__ import annotations

import csv
import io
import os
import re
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Iterable, Literal, Sequence

from miburi.errors import DataError, MiburiError
from miburi.utils.atomic import atomic_write_text

GESTURES: tuple[str, ...] = (
    "pick-bag",
    "drop-bag",
    "follow-me",
    "stop-follow-me",
    "bring-drink",
    "bring-food",
    "on-the-left",
    "on-the-right",
    "yes",
    "no",
)
NEGATIVE = "none"  # optional "no command" class: the recognizer's "nothing to do", never mapped to a command
CLASSES: tuple[str, ...] = GESTURES + (NEGATIVE,)
VIDEO_EXTS: tuple[str, ...] = (".mp4", ".avi", ".mkv", ".mov", ".webm", ".mpg")
TEST_REPS: tuple[int, ...] = (4,)
ANNOTATIONS = "annotations.csv"
CLASS_IND = "classInd.txt"
ANNOTATION_COLUMNS: tuple[str, ...] = (
    "path", "gesture", "user", "repetition", "frames", "fps", "width", "height",
    "start_frame", "end_frame",
)

_NAME_RE = re.compile(r"^[a-z0-9](?:[a-z0-9-]*[a-z0-9])?$")
_CLIP_RE = re.compile(r"^(?P<gesture>[a-z0-9][a-z0-9-]*)/u(?P<user>\d+)_r(?P<rep>\d+)$")
_STEM_RE = re.compile(r"^u(?P<user>\d+)_r(?P<rep>\d+)$")


def check_gesture(name: str, *, where: str = "") -> str:
    """Return `name` if it can name a class (a folder, a list entry, a map key), else raise
    naming it and where it was found."""
    if not isinstance(name, str) or not _NAME_RE.match(name):
        at = f" in {where}" if where else ""
        raise MiburiError(f"bad gesture name {name!r}{at}: use lowercase letters, digits and '-' "
                          "(e.g. wave-hello), starting and ending with a letter or digit")
    return name


def check_paper_gesture(name: str, *, where: str = "") -> str:
    """Return `name` if it is one of the paper's classes (what the generator can render)."""
    if name not in CLASSES:
        at = f" in {where}" if where else ""
        raise MiburiError(f"unknown gesture {name!r}{at}; expected one of {', '.join(CLASSES)}")
    return name


def vocabulary(names: Iterable[str], *, listed: Sequence[str] = ()) -> list[str]:
    """The class list of a set whose clips have `names`: `listed` (a classInd.txt's order) with
    any name it lacks appended, or without a list the paper's ten (+ `none` when present) when
    every name is the paper's, else the names sorted with `none` last."""
    names = set(names)
    if listed:
        return list(listed) + sorted(names - set(listed))
    if names <= set(CLASSES):
        return list(GESTURES) + ([NEGATIVE] if NEGATIVE in names else [])
    return sorted(names - {NEGATIVE}) + ([NEGATIVE] if NEGATIVE in names else [])


def _order(classes: Sequence[str]):
    """Sort key for annotation rows: class order, then user, then repetition."""
    rank = {c: i for i, c in enumerate(classes)}
    return lambda a: (rank[a.gesture], a.user, a.repetition)


@dataclass(frozen=True, order=True)
class ClipId:
    """A clip's identity; ``str(clip)`` is the canonical ``<gesture>/u<UU>_r<R>``."""

    gesture: str
    user: int
    rep: int

    def __str__(self) -> str:
        return f"{self.gesture}/{self.stem}"

    @property
    def stem(self) -> str:
        return f"u{self.user:02d}_r{self.rep}"

    @property
    def split(self) -> str:
        return split_of(self.rep)


def parse_clip_id(text: str) -> ClipId:
    """Parse ``<gesture>/u<UU>_r<R>`` (an extension or a ``videos/`` prefix is tolerated)."""
    s = str(text).replace("\\", "/").strip()
    if s.startswith("videos/"):
        s = s[len("videos/"):]
    root, ext = os.path.splitext(s)
    if ext.lower() in VIDEO_EXTS + (".npz",):
        s = root
    m = _CLIP_RE.match(s)
    if not m:
        raise MiburiError(f"bad clip id {text!r}; expected <gesture>/u<UU>_r<R>, e.g. pick-bag/u01_r1")
    check_gesture(m["gesture"], where=f"clip id {text!r}")
    return ClipId(m["gesture"], int(m["user"]), int(m["rep"]))


def clip_id(gesture: str, user: int, rep: int) -> str:
    return str(ClipId(check_gesture(gesture), int(user), int(rep)))


def split_of(rep: int, *, test_reps: Sequence[int] = TEST_REPS) -> Literal["train", "test"]:
    """The paper's protocol: the listed repetitions test, all others train."""
    return "test" if int(rep) in test_reps else "train"


@dataclass(frozen=True)
class Annotation:
    """One annotations.csv row. `path` is relative to ROOT; frames are 1-based, inclusive."""

    path: str
    gesture: str
    user: int
    repetition: int
    frames: int
    fps: float
    width: int
    height: int
    start_frame: int
    end_frame: int

    @property
    def clip(self) -> ClipId:
        return ClipId(self.gesture, self.user, self.repetition)

    @property
    def split(self) -> str:
        return split_of(self.repetition)


def video_path(root: str | os.PathLike, clip: ClipId | str, ext: str = ".mp4") -> Path:
    c = clip if isinstance(clip, ClipId) else parse_clip_id(clip)
    return Path(root) / "videos" / c.gesture / f"{c.stem}{ext}"


def scan_videos(root: str | os.PathLike) -> list[tuple[ClipId, Path]]:
    """Clips found on disk under ROOT/videos (for recordings that have no annotations.csv yet)."""
    vdir = Path(root) / "videos"
    if not vdir.is_dir():
        raise DataError(f"{vdir}: no videos/ folder (expected ROOT/videos/<gesture>/u<UU>_r<R>.mp4)")
    out: list[tuple[ClipId, Path]] = []
    for gdir in sorted(p for p in vdir.iterdir() if p.is_dir()):
        check_gesture(gdir.name, where=str(gdir))
        for f in sorted(gdir.iterdir()):
            if f.suffix.lower() not in VIDEO_EXTS or f.name.startswith("."):
                continue
            m = _STEM_RE.match(f.stem)
            if not m:
                raise DataError(f"{f}: video name must be u<UU>_r<R>{f.suffix}")
            out.append((ClipId(gdir.name, int(m["user"]), int(m["rep"])), f))
    return out


def read_annotations(root: str | os.PathLike) -> list[Annotation]:
    """Rows of ROOT/annotations.csv, validated (unknown gestures and bad numbers raise)."""
    path = Path(root) / ANNOTATIONS
    if not path.is_file():
        raise DataError(f"{path}: missing (a MIBURI root needs annotations.csv)")
    types = {f.name: f.type for f in fields(Annotation)}
    rows: list[Annotation] = []
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in ANNOTATION_COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise DataError(f"{path}: missing columns {', '.join(missing)}")
        for n, rec in enumerate(reader, start=2):
            try:
                vals = {}
                for c in ANNOTATION_COLUMNS:
                    t = types[c]
                    vals[c] = int(rec[c]) if t in ("int", int) else float(rec[c]) if t in ("float", float) else rec[c]
            except (TypeError, ValueError):
                raise DataError(f"{path}:{n}: bad value in row {rec}") from None
            check_gesture(vals["gesture"], where=f"{path}:{n}")
            rows.append(Annotation(**vals))
    return rows


def write_annotations(root: str | os.PathLike, rows: Iterable[Annotation]) -> Path:
    """Write ROOT/annotations.csv atomically, sorted by clip id so reruns give the same bytes."""
    path = Path(root) / ANNOTATIONS
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(ANNOTATION_COLUMNS), lineterminator="\n")
    w.writeheader()
    rows = list(rows)
    for r in sorted(rows, key=_order(vocabulary(r.gesture for r in rows))):
        d = asdict(r)
        d["fps"] = f"{r.fps:g}"
        w.writerow(d)
    atomic_write_text(path, buf.getvalue())
    return path


def protocol_split(
    rows: Iterable[Annotation], *, test_reps: Sequence[int] = TEST_REPS
) -> tuple[list[Annotation], list[Annotation]]:
    """(train, test) under the paper's protocol."""
    rows = list(rows)
    train = [r for r in rows if split_of(r.repetition, test_reps=test_reps) == "train"]
    test = [r for r in rows if split_of(r.repetition, test_reps=test_reps) == "test"]
    return train, test


def class_index(*, include_none: bool = False, classes: Sequence[str] | None = None) -> dict[str, int]:
    """Class name -> 1-based index, as in classInd.txt (the paper's classes unless `classes`)."""
    names = classes if classes is not None else CLASSES if include_none else GESTURES
    return {g: i + 1 for i, g in enumerate(names)}


def write_tsn_lists(
    root: str | os.PathLike, rows: Iterable[Annotation], *,
    include_none: bool | None = None, test_reps: Sequence[int] = TEST_REPS, listed: Sequence[str] = (),
) -> tuple[Path, Path, Path]:
    """Write classInd.txt ("1 pick-bag"), trainlist.txt ("pick-bag/u01_r1.mp4 1") and
    testlist.txt ("pick-bag/u01_r4.mp4") as UCF101 does, paths relative to ROOT/videos.

    The classes are `vocabulary` of the rows (kept in `listed`'s order where given): for the
    paper's gestures, `none` is class 11 when any row has it (or include_none=True)."""
    rows = list(rows)
    names = {r.gesture for r in rows}
    if include_none is None:
        include_none = NEGATIVE in names
    classes = vocabulary(names | ({NEGATIVE} if include_none else set()), listed=listed)
    if not include_none and NEGATIVE in classes:
        classes.remove(NEGATIVE)
    idx = class_index(classes=classes)
    root = Path(root)
    train, test = protocol_split(rows, test_reps=test_reps)

    def rel(r: Annotation) -> str:
        p = r.path.replace("\\", "/")
        return p[len("videos/"):] if p.startswith("videos/") else p

    key = _order(classes)
    for r in rows:
        if r.gesture not in idx:
            raise MiburiError(f"{r.path}: class {r.gesture!r} present but include_none=False")
    paths = (root / CLASS_IND, root / "trainlist.txt", root / "testlist.txt")
    atomic_write_text(paths[0], "".join(f"{i} {g}\n" for g, i in idx.items()))
    atomic_write_text(paths[1], "".join(f"{rel(r)} {idx[r.gesture]}\n" for r in sorted(train, key=key)))
    atomic_write_text(paths[2], "".join(f"{rel(r)}\n" for r in sorted(test, key=key)))
    return paths


def read_class_index(path: str | os.PathLike) -> dict[str, int]:
    """classInd.txt -> {name: 1-based index}."""
    out: dict[str, int] = {}
    p = Path(path)
    try:
        lines = p.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise DataError(f"{p}: cannot read ({exc.strerror})") from None
    for n, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        parts = line.split()
        if len(parts) != 2 or not parts[0].isdigit():
            raise DataError(f"{p}:{n}: expected '<index> <class>', got {line!r}")
        out[check_gesture(parts[1], where=f"{p}:{n}")] = int(parts[0])
    return out


def listed_classes(root: str | os.PathLike) -> list[str]:
    """ROOT/classInd.txt's classes in index order, or [] where the root has none."""
    path = Path(root) / CLASS_IND
    if not path.is_file():
        return []
    index = read_class_index(path)
    return sorted(index, key=index.get)


def read_split_list(path: str | os.PathLike, class_ind: dict[str, int] | None = None) -> list[tuple[str, int]]:
    """trainlist/testlist -> [(path relative to ROOT/videos, 0-based label)]; the label comes
    from the line when present, else from the gesture folder (UCF101's testlist has none)."""
    p = Path(path)
    try:
        lines = p.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise DataError(f"{p}: cannot read ({exc.strerror})") from None
    out = []
    for n, line in enumerate(lines, start=1):
        parts = line.split()
        if not parts:
            continue
        folder = parts[0].replace("\\", "/").split("/")[0]
        check_gesture(folder, where=f"{p}:{n}")
        if len(parts) > 1:
            if not parts[-1].isdigit():
                raise DataError(f"{p}:{n}: bad class index {parts[-1]!r}")
            label = int(parts[-1]) - 1
        elif class_ind is not None:
            if folder not in class_ind:
                raise DataError(f"{p}:{n}: class {folder!r} is not in the class index")
            label = class_ind[folder] - 1
        elif folder in CLASSES:
            label = CLASSES.index(folder)
        else:
            raise DataError(f"{p}:{n}: no class index for {folder!r} (give the line one, or read classInd.txt)")
        out.append((parts[0], label))
    return out
