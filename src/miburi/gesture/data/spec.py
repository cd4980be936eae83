"""Gesture data sets named on the command line: ``KIND:ROOT[:OPTION]``, summed with '+'.

``miburi:ROOT[:train|test|all]`` (default all; ``:train@users=3,4`` / ``:test@users=3,4`` hold
people 3 and 4 out instead of repetition 4), ``isogd:ROOT:train|valid|test``,
``ucf:ROOT:train|test|LISTFILE``, ``folder:ROOT``. One string names what to extract, train or
evaluate on, the same way `miburi flow` names flow data sets.
"""

from __future__ import annotations

from miburi.errors import MiburiError
from miburi.utils.spec import Grammar, Kind

from .base import GestureDataset, VideoItem
from .folder import load_folder
from .isogd import SPLITS as ISOGD_SPLITS
from .isogd import load_isogd
from .miburi import SPLITS as MIBURI_SPLITS
from .miburi import is_split as is_miburi_split
from .miburi import load_miburi
from .ucf import load_ucf

GRAMMAR = Grammar("gesture data spec", [
    Kind("miburi", load_miburi, MIBURI_SPLITS, "all", accepts=is_miburi_split,
         help="miburi:ROOT[:train|test|all|train@users=U,..|test@users=U,..]"),
    Kind("isogd", load_isogd, ISOGD_SPLITS, None, help="isogd:ROOT:train|valid|test"),
    Kind("ucf", load_ucf, None, None, help="ucf:ROOT:train|test|LISTFILE"),
    Kind("folder", load_folder, help="folder:ROOT"),
], join=lambda datasets: concat(datasets))
SPEC_HELP = GRAMMAR.help()
KINDS = GRAMMAR.kinds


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
    return GRAMMAR.parse(spec)
