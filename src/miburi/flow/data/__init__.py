"""Flow data sets (FlyingChairs, MPI-Sintel, KITTI 2015, generic pairs) and the Chairs generator.

Names resolve on first use, so ``miburi data chairs`` (which needs no torch) starts quickly.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "FlowDataset": "base", "PairFiles": "base",
    "FlyingChairs": "chairs", "Sintel": "sintel", "Kitti2015": "kitti", "FlowPairs": "pairs",
    "FlowConcat": "spec", "parse_dataset_spec": "spec", "SPEC_HELP": "spec",
    "motion_boundary_mask": "masks",
    "generate_chairs": "synth_chairs", "render_pair": "synth_render", "pair_rng": "synth_render",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
