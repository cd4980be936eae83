"""MPI-Sintel training set (clean or final pass), as published.

``ROOT/training/<pass>/<scene>/frame_XXXX.png`` with ``training/flow/<scene>/frame_XXXX.flo``
(frame XXXX to XXXX+1). ``training/occlusions`` and ``training/invalid`` give the "occ" and
"invalid" evaluation masks where those folders exist. `valid` stays every finite pixel, as in
FlowNet's (and the paper's) Sintel-training EPE, so numbers compare with published ones; the
"invalid" mask lets evaluation report the rest separately. ROOT may point at ``training/``.
"""

from __future__ import annotations

import os
from pathlib import Path

from miburi.errors import MiburiError
from miburi.flow.data.base import FlowDataset, PairFiles, list_dir, require_dir

PASSES = ("clean", "final")


class Sintel(FlowDataset):
    """Consecutive-frame pairs of every scene, named '<scene>/frame_XXXX'."""

    def __init__(self, root: str | os.PathLike, *, pass_name: str = "clean"):
        if pass_name not in PASSES:
            raise MiburiError(f"Sintel pass {pass_name!r}: expected one of {', '.join(PASSES)}")
        root = require_dir(Path(root).expanduser(), "the MPI-Sintel folder (with training/)")
        train = root if (root / "flow").is_dir() else root / "training"
        flow_dir = require_dir(train / "flow", "MPI-Sintel ground truth (training/flow/<scene>/*.flo)")
        img_dir = require_dir(train / pass_name, f"MPI-Sintel {pass_name} images "
                              f"(training/{pass_name}/<scene>/frame_XXXX.png)")
        occ_dir, inv_dir = train / "occlusions", train / "invalid"
        samples = []
        for scene in sorted(d for d in list_dir(flow_dir) if (flow_dir / d).is_dir()):
            images = list_dir(require_dir(img_dir / scene, f"the {pass_name} images of scene {scene}"))
            occ = list_dir(occ_dir / scene) if (occ_dir / scene).is_dir() else set()
            inv = list_dir(inv_dir / scene) if (inv_dir / scene).is_dir() else set()
            for flo in sorted(f for f in list_dir(flow_dir / scene) if f.endswith(".flo")):
                stem = flo[:-4]  # frame_0001
                prefix, _, number = stem.rpartition("_")
                if not number.isdigit():
                    raise MiburiError(f"{flow_dir / scene / flo}: expected a name like frame_0001.flo")
                nxt = f"{prefix}_{int(number) + 1:0{len(number)}d}.png"
                for name in (stem + ".png", nxt):
                    if name not in images:
                        raise MiburiError(f"{img_dir / scene / name}: expected image is missing "
                                          f"(for {flow_dir / scene / flo})")
                masks = {key: (folder / scene / (stem + ".png"), "white")
                         for key, folder, names in (("occ", occ_dir, occ), ("invalid", inv_dir, inv))
                         if stem + ".png" in names}
                samples.append(PairFiles(f"{scene}/{stem}", img_dir / scene / (stem + ".png"),
                                         img_dir / scene / nxt, flow_dir / scene / flo, masks))
        super().__init__(samples, root=root,
                         what=f"{flow_dir}/<scene>/frame_XXXX.flo with {pass_name} images")
        self.pass_name = pass_name
