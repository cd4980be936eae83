"""Where shipped models live: `$MIBURI_MODELS`, else the repository's `models/` folder."""

from __future__ import annotations

import os
from pathlib import Path


def models_dir() -> Path | None:
    env = os.environ.get("MIBURI_MODELS")
    if env:
        return Path(env)
    repo = Path(__file__).resolve().parents[2] / "models"
    return repo if repo.is_dir() else None


def shipped_flow_weights() -> Path | None:
    """The shipped flow network (models/flow/*.safetensors with its card), if any."""
    root = models_dir()
    if root is None:
        return None
    found = sorted((root / "flow").glob("*.safetensors"))
    return found[0] if found else None


def shipped_gesture_model() -> Path | None:
    """The shipped gesture model folder (models/gesture, a TSN card.json or a window model)."""
    root = models_dir()
    if root is None:
        return None
    for name in ("gesture", "tsn"):
        d = root / name
        if (d / "card.json").is_file() or (d / "recognizer.json").is_file():
            return d
    return None
