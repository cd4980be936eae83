"""Training checkpoints: one file, written atomically, readable without pickled code.

``OUT/last.ckpt`` is replaced by ``os.replace`` only after the new one is complete and fsynced,
so a run killed at any instant (SIGKILL included) leaves the previous checkpoint intact. The
file is a plain ``torch.save`` dict of tensors, numbers and strings (``weights_only`` loads it),
with the model weights under "state_dict" so ``--weights last.ckpt --model NAME`` works as well.
"""

from __future__ import annotations

from pathlib import Path

from miburi.errors import MiburiError
from miburi.utils import training

FORMAT = "miburi-flow-train/1"
LAST = "last.ckpt"


def save_checkpoint(path: str | Path, payload: dict) -> None:
    training.save_checkpoint(path, payload, fmt=FORMAT)


def load_checkpoint(path: str | Path) -> dict:
    return training.load_checkpoint(path, fmt=FORMAT)


def check_compatible(ckpt: dict, path: Path, *, model: str | None, width: float | None) -> None:
    """A checkpoint of another network or width cannot continue this run: say so in one line."""
    have_m, have_w = ckpt.get("model"), float(ckpt.get("width", 1.0))
    if (model is not None and model.lower() != have_m) or (width is not None and float(width) != have_w):
        want = f"{model or have_m} width {width if width is not None else have_w:g}"
        raise MiburiError(f"{path}: checkpoint is for {have_m} width {have_w:g}, not {want}; "
                          f"use another --out or drop --model/--width to continue it")
