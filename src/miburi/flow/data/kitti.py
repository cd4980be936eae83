"""KITTI 2015 flow training set, as published.

``ROOT/training/image_2/XXXXXX_10.png`` and ``_11.png`` with ``flow_occ/XXXXXX_10.png``
(sparse: `valid` marks pixels with ground truth). Where ``flow_noc`` exists, the "occ" mask
is the pixels valid in flow_occ but not in flow_noc. ROOT may point at ``training/``.
"""

from __future__ import annotations

import os
from pathlib import Path

from miburi.errors import MiburiError
from miburi.flow.data.base import FlowDataset, PairFiles, list_dir, require_dir


class Kitti2015(FlowDataset):
    """Pairs (frame 10, frame 11) named by their six-digit scene number."""

    def __init__(self, root: str | os.PathLike):
        root = require_dir(Path(root).expanduser(), "the KITTI 2015 folder (with training/)")
        train = root if (root / "image_2").is_dir() else root / "training"
        img_dir = require_dir(train / "image_2", "KITTI images (training/image_2/XXXXXX_10.png)")
        flow_dir = require_dir(train / "flow_occ", "KITTI ground truth (training/flow_occ/XXXXXX_10.png)")
        noc_dir = train / "flow_noc"
        images, flows = list_dir(img_dir), list_dir(flow_dir)
        nocs = list_dir(noc_dir) if noc_dir.is_dir() else set()
        samples = []
        for first in sorted(f for f in images if f.endswith("_10.png")):
            scene = first[:-len("_10.png")]
            second = scene + "_11.png"
            if second not in images:
                raise MiburiError(f"{img_dir / second}: expected image is missing (pair of {first})")
            if first not in flows:
                raise MiburiError(f"{flow_dir / first}: expected ground truth is missing")
            masks = {"occ": (noc_dir / first, "kitti_noc")} if first in nocs else {}
            samples.append(PairFiles(scene, img_dir / first, img_dir / second, flow_dir / first, masks))
        super().__init__(samples, root=root, what=f"{img_dir}/XXXXXX_10.png")
