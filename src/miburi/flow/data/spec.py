"""Data sets named on the command line: ``KIND:ROOT[:OPTION]``, summed with '+'.

``chairs:ROOT[:train|test|all]`` (default test), ``sintel:ROOT:clean|final``, ``kitti:ROOT``,
``pairs:ROOT``; e.g. ``chairs:A:train+sintel:B:clean``. One string names what to train or
evaluate on, so scripts and configs never need loader-specific flags.
"""

from __future__ import annotations

import bisect
from pathlib import Path

import numpy as np
from torch.utils.data import ConcatDataset, Dataset

from miburi.errors import MiburiError
from miburi.flow.data.chairs import SPLITS, FlyingChairs
from miburi.flow.data.kitti import Kitti2015
from miburi.flow.data.pairs import FlowPairs
from miburi.flow.data.sintel import PASSES, Sintel

# kind -> (class, option keyword, allowed options, default option; None = option required)
KINDS = {
    "chairs": (FlyingChairs, "split", SPLITS, "test"),
    "sintel": (Sintel, "pass_name", PASSES, None),
    "kitti": (Kitti2015, None, (), None),
    "pairs": (FlowPairs, None, (), None),
}
SPEC_HELP = ("chairs:ROOT[:train|test|all], sintel:ROOT:clean|final, kitti:ROOT, pairs:ROOT; "
             "join several with '+'")
_EXTRA_HELP: list[str] = []


def register_kind(kind: str, cls, key: str | None, options: tuple, default: str | None, *, help: str) -> None:
    """Add a data set kind from a higher layer (the gesture package's frame pairs with exact flow)
    without the flow layer importing it. `cls(root, **{key: option})` must honour the FlowDataset
    contract: (img1, img2, flow, valid) samples, `names`, `masks(i)`."""
    if kind not in KINDS:
        _EXTRA_HELP.append(help)
    KINDS[kind] = (cls, key, options, default)


def spec_help() -> str:
    return SPEC_HELP + "".join(f"; {h}" for h in _EXTRA_HELP)


class FlowConcat(ConcatDataset):
    """A sum of flow data sets that still offers `names` and `masks(i)`."""

    def __init__(self, datasets: list[Dataset]):
        super().__init__(datasets)
        self.names = [n for d in datasets for n in d.names]

    def masks(self, index: int, **kw) -> dict[str, np.ndarray]:
        if index < 0:
            index += len(self)
        which = bisect.bisect_right(self.cumulative_sizes, index)
        start = self.cumulative_sizes[which - 1] if which else 0
        return self.datasets[which].masks(index - start, **kw)


def _parse_term(term: str) -> Dataset:
    kind, sep, rest = term.partition(":")
    if kind not in KINDS or not sep or not rest:
        raise MiburiError(f"dataset spec {term!r}: expected KIND:ROOT[:OPTION] ({spec_help()})")
    cls, key, options, default = KINDS[kind]
    root, option = rest, default
    head, colon, tail = rest.rpartition(":")
    if colon and tail in options:
        root, option = head, tail
    elif colon and options and "/" not in tail and not Path(rest).exists():
        raise MiburiError(f"dataset spec {term!r}: unknown {kind} option {tail!r} "
                          f"(expected {' or '.join(options)})")
    elif key is not None and default is None:
        raise MiburiError(f"dataset spec {term!r}: {kind} needs one of {', '.join(options)} "
                          f"(e.g. {kind}:{rest}:{options[0]})")
    if not root:
        raise MiburiError(f"dataset spec {term!r}: missing ROOT ({spec_help()})")
    return cls(root, **({key: option} if key else {}))


def parse_dataset_spec(spec: str) -> Dataset:
    """A data set for `spec`; a sum of several is a :class:`FlowConcat` (names kept in order)."""
    terms = [t.strip() for t in str(spec).split("+")]
    if not all(terms):
        raise MiburiError(f"dataset spec {spec!r}: empty term ({spec_help()})")
    datasets = [_parse_term(t) for t in terms]
    return datasets[0] if len(datasets) == 1 else FlowConcat(datasets)
