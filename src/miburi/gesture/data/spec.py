"""Gesture data sets named on the command line: ``KIND:ROOT[:OPTION]``, summed with '+'.

``miburi:ROOT[:train|test|all]`` (default all; ``:train@users=3,4`` / ``:test@users=3,4`` hold
people 3 and 4 out instead of repetition 4), ``isogd:ROOT:train|valid|test``,
``ucf:ROOT:train|test|LISTFILE``, ``folder:ROOT``. One string names what to extract, train or
evaluate on, the same way `miburi flow` names flow data sets.
"""

from __future__ import annotations

from pathlib import Path

from miburi.errors import MiburiError

from .base import GestureDataset, VideoItem
from .folder import load_folder
from .isogd import SPLITS as ISOGD_SPLITS
from .isogd import load_isogd
from .miburi import SPLITS as MIBURI_SPLITS
from .miburi import is_split as is_miburi_split
from .miburi import load_miburi
from .ucf import load_ucf

SPEC_HELP = ("miburi:ROOT[:train|test|all|train@users=U,..|test@users=U,..], isogd:ROOT:train|valid|test, "
             "ucf:ROOT:train|test|LISTFILE, folder:ROOT; join several with '+'")
# kind -> (loader, allowed options (None = any text), default option (None = required, "" = takes none))
KINDS = {
    "miburi": (load_miburi, MIBURI_SPLITS, "all"),
    "isogd": (load_isogd, ISOGD_SPLITS, None),
    "ucf": (load_ucf, None, None),
    "folder": (load_folder, (), ""),
}


def _parse_term(term: str) -> GestureDataset:
    kind, sep, rest = term.partition(":")
    if kind not in KINDS or not sep or not rest:
        raise MiburiError(f"gesture data spec {term!r}: expected KIND:ROOT[:OPTION] ({SPEC_HELP})")
    loader, options, default = KINDS[kind]
    head, colon, tail = rest.rpartition(":")
    if default == "":
        return loader(rest)
    if colon and head and (options is None or tail in options or (kind == "miburi" and is_miburi_split(tail))):
        root, option = head, tail
    elif colon and head and Path(head).is_dir():
        raise MiburiError(f"gesture data spec {term!r}: unknown {kind} option {tail!r} "
                          f"(expected {' or '.join(options)})")
    elif default is None:
        example = "train" if options is None else options[0]
        raise MiburiError(f"gesture data spec {term!r}: {kind} needs an option (e.g. {kind}:{rest}:{example})")
    else:
        root, option = rest, default
    return loader(root, option)


def concat(datasets: list[GestureDataset]) -> GestureDataset:
    """A sum of data sets; classes are merged by name so labels stay meaningful."""
    classes: list[str] = []
    for d in datasets:
        classes += [c for c in d.classes if c not in classes]
    items: list[VideoItem] = []
    meta: dict[str, dict] = {}
    owner: dict[str, str] = {}
    for d in datasets:
        for it in d.items:
            if it.clip_id in owner:
                raise MiburiError(f"clip {it.clip_id!r} is in both {owner[it.clip_id]} and {d.name}; "
                                  "clip ids must be unique (extract them separately)")
            owner[it.clip_id] = d.name
            label = classes.index(d.classes[it.label]) if it.label >= 0 else -1
            items.append(VideoItem(it.path, label, it.clip_id))
        meta.update(d.meta)
    return GestureDataset("+".join(d.name for d in datasets), classes, items, meta)


def parse_gesture_spec(spec: str) -> GestureDataset:
    terms = [t.strip() for t in str(spec).split("+")]
    if not all(terms):
        raise MiburiError(f"gesture data spec {spec!r}: empty term ({SPEC_HELP})")
    datasets = [_parse_term(t) for t in terms]
    return datasets[0] if len(datasets) == 1 else concat(datasets)
