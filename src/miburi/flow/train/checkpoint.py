"""Training checkpoints: one file, written atomically, readable without pickled code.

``OUT/last.ckpt`` is replaced by ``os.replace`` only after the new one is complete and fsynced,
so a run killed at any instant (SIGKILL included) leaves the previous checkpoint intact. The
file is a plain ``torch.save`` dict of tensors, numbers and strings (``weights_only`` loads it),
with the model weights under "state_dict" so ``--weights last.ckpt --model NAME`` works as well.
"""

from __future__ import annotations

from pathlib import Path

import torch

from miburi.errors import MiburiError
from miburi.utils.atomic import atomic_path

FORMAT = "miburi-flow-train/1"
LAST = "last.ckpt"


def save_checkpoint(path: str | Path, payload: dict) -> None:
    payload = {"format": FORMAT, **payload}
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def load_checkpoint(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise MiburiError(f"{path}: checkpoint not found")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any decoder failure means "not a checkpoint"
        raise MiburiError(f"{path}: cannot read checkpoint ({type(exc).__name__}: {str(exc)[:120]})") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise MiburiError(f"{path}: not a miburi training checkpoint (expected format {FORMAT})")
    return ckpt


def clean_stale_temps(out: Path) -> None:
    """Temp files of a save that a kill interrupted (atomic_path names them '.<stem>.tmp<pid>')."""
    for p in out.glob(".*.tmp*"):
        p.unlink(missing_ok=True)


def check_compatible(ckpt: dict, path: Path, *, model: str | None, width: float | None) -> None:
    """A checkpoint of another network or width cannot continue this run: say so in one line."""
    have_m, have_w = ckpt.get("model"), float(ckpt.get("width", 1.0))
    if (model is not None and model.lower() != have_m) or (width is not None and float(width) != have_w):
        want = f"{model or have_m} width {width if width is not None else have_w:g}"
        raise MiburiError(f"{path}: checkpoint is for {have_m} width {have_w:g}, not {want}; "
                          f"use another --out or drop --model/--width to continue it")
