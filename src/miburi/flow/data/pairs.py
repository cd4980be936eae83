"""The generic pairs layout: one folder per sample, for any user's own data and generators.

``ROOT/<sample>/frame1.<ext>``, ``frame2.<ext>`` and ``flow.flo`` or ``flow.png`` (KITTI
16-bit format; its invalid pixels are excluded), with an optional ``mask.png`` (white = the
moving person/object) that evaluation reports EPE on as the "person" mask.
"""

from __future__ import annotations

import os
from pathlib import Path

from miburi.errors import MiburiError
from miburi.flow.data.base import FlowDataset, PairFiles, list_dir, require_dir

IMAGE_EXTS = (".png", ".jpg", ".jpeg", ".ppm", ".bmp", ".webp", ".tif", ".tiff")
FLOW_NAMES = ("flow.flo", "flow.png")


def _find_image(files: set[str], stem: str) -> str | None:
    return next((f for f in sorted(files) if f.startswith(stem + ".")
                 and Path(f).suffix.lower() in IMAGE_EXTS), None)


class FlowPairs(FlowDataset):
    """Every sub-folder of ROOT holding a frame1.<ext>, named by the folder."""

    def __init__(self, root: str | os.PathLike):
        root = require_dir(Path(root).expanduser(), "a folder of <sample>/frame1.png, frame2.png, flow.flo")
        samples = []
        for name in sorted(d for d in list_dir(root) if (root / d).is_dir()):
            files = list_dir(root / name)
            first = _find_image(files, "frame1")
            if first is None:
                continue  # not a sample folder
            second = _find_image(files, "frame2")
            if second is None:
                raise MiburiError(f"{root / name / 'frame2'}{Path(first).suffix}: expected image is missing")
            flow = next((f for f in FLOW_NAMES if f in files), None)
            if flow is None:
                raise MiburiError(f"{root / name / 'flow.flo'}: expected ground truth (flow.flo or flow.png)")
            masks = {"person": (root / name / "mask.png", "white")} if "mask.png" in files else {}
            samples.append(PairFiles(name, root / name / first, root / name / second,
                                     root / name / flow, masks))
        super().__init__(samples, root=root, what=f"{root}/<sample>/frame1.png, frame2.png, flow.flo")
