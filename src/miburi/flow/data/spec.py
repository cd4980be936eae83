"""Data sets named on the command line: ``KIND:ROOT[:OPTION]``, summed with '+'.

``chairs:ROOT[:train|test|all]`` (default test), ``sintel:ROOT:clean|final``, ``kitti:ROOT``,
``pairs:ROOT``; e.g. ``chairs:A:train+sintel:B:clean``. One string names what to train or
evaluate on, so scripts and configs never need loader-specific flags.
"""

from __future__ import annotations

import bisect

import numpy as np
from torch.utils.data import ConcatDataset, Dataset

from miburi.flow.data.chairs import SPLITS, FlyingChairs
from miburi.flow.data.kitti import Kitti2015
from miburi.flow.data.pairs import FlowPairs
from miburi.flow.data.sintel import PASSES, Sintel
from miburi.utils.spec import Grammar, Kind

GRAMMAR = Grammar("dataset spec", [
    Kind("chairs", lambda root, split: FlyingChairs(root, split=split), SPLITS, "test", help="chairs:ROOT[:train|test|all]"),
    Kind("sintel", lambda root, p: Sintel(root, pass_name=p), PASSES, None, help="sintel:ROOT:clean|final"),
    Kind("kitti", Kitti2015, help="kitti:ROOT"),
    Kind("pairs", FlowPairs, help="pairs:ROOT"),
], join=lambda datasets: FlowConcat(datasets))
SPEC_HELP = GRAMMAR.help()


def register_kind(kind: Kind) -> None:
    """Add a data set kind from a higher layer (the gesture package's frame pairs with exact flow)
    without the flow layer importing it; the CLI, above both, calls it. `kind.load(root, option)`
    must honour the FlowDataset contract: (img1, img2, flow, valid) samples, `names`, `masks(i)`."""
    GRAMMAR.register(kind)


def spec_help() -> str:
    return GRAMMAR.help()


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


def prepare_random_access(dataset: Dataset, *, progress: bool = True) -> None:
    """Let every member that is slow to index at random (`prepare_random_access()`: a generated
    gesture set decodes a clip per draw) get ready for training's shuffled draws."""
    for member in getattr(dataset, "datasets", None) or [dataset]:
        if hasattr(member, "prepare_random_access"):
            member.prepare_random_access(progress=progress)


def parse_dataset_spec(spec: str) -> Dataset:
    """A data set for `spec`; a sum of several is a :class:`FlowConcat` (names kept in order)."""
    return GRAMMAR.parse(spec)
