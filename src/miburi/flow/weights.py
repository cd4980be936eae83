"""Weights on disk: safetensors plus a small JSON model card, never pickles.

`F.safetensors` sits beside `F.json` (keys at least model, width); the card is what lets
`--weights F` alone name the network and its width.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch
import torch.nn as nn

from miburi.errors import MiburiError
from miburi.utils.atomic import atomic_path, atomic_write_text


def card_path(weights: str | Path) -> Path:
    return Path(weights).with_suffix(".json")


def read_card(weights: str | Path) -> dict:
    path = card_path(weights)
    if not path.exists():
        return {}
    try:
        card = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise MiburiError(f"{path}: not a readable JSON model card ({exc})") from None
    if not isinstance(card, dict):
        raise MiburiError(f"{path}: model card must be a JSON object")
    if card.get("model") is not None and not isinstance(card["model"], str):
        raise MiburiError(f"{path}: \"model\" must name a network (a string), got {card['model']!r}")
    if card.get("width") is not None and (isinstance(card["width"], bool) or not isinstance(card["width"], (int, float))):
        raise MiburiError(f"{path}: \"width\" must be a number, got {card['width']!r}")
    return card


def check_card(card: dict, *, model: str, width: float | None, where: str | Path, what: str = "weights",
               arch: dict | None = None) -> None:
    """A card that names another network or width than the caller's is an error, not a silent
    mismatch; a card without those keys (or no card) leaves the state dict's keys to decide."""
    if card.get("model") and card["model"] != model.lower():  # registry names are lower case
        raise MiburiError(f"{where}: {what} are for {card['model']!r}, not {model!r}")
    if width is not None and card.get("width") is not None and float(card["width"]) != float(width):
        raise MiburiError(f"{where}: {what} are for width {card['width']}, not {width}")
    if arch is not None and dict(card.get("arch") or {}) != dict(arch):
        raise MiburiError(f"{where}: {what} are for architecture options {card.get('arch') or 'default'}, "
                          f"not {arch or 'default'}")


def save_weights(model: nn.Module, path: str | Path, card: dict) -> None:
    """Write weights and card atomically; the card is written last so a card implies weights."""
    save_state(model.state_dict(), path, card)


def save_state(state: dict[str, torch.Tensor], path: str | Path, card: dict, *, dtype: torch.dtype | None = None) -> None:
    """`save_weights` for a state dict; `dtype` casts floating tensors (fp16 halves a copy kept in git,
    and loading casts back to the model's dtype)."""
    from safetensors.torch import save_file

    path = Path(path)
    state = {k: (v.to(dtype) if dtype is not None and v.is_floating_point() else v).detach().contiguous().cpu()
             for k, v in state.items()}
    with atomic_path(path) as tmp:
        save_file(state, str(tmp))
    atomic_write_text(card_path(path), json.dumps(card, indent=2, sort_keys=True) + "\n")


def load_state(path: str | Path) -> dict[str, torch.Tensor]:
    path = Path(path)
    if not path.is_file():
        raise MiburiError(f"{path}: weights file not found")
    try:
        if path.suffix == ".safetensors":
            from safetensors.torch import load_file

            return load_file(str(path))
        state = torch.load(path, map_location="cpu", weights_only=True)
    except MiburiError:
        raise
    except Exception as exc:  # noqa: BLE001 - any decoder failure means "not weights"
        raise MiburiError(f"{path}: cannot read weights ({type(exc).__name__}: {str(exc)[:120]})") from None
    for key in ("state_dict", "model"):
        if isinstance(state, dict) and isinstance(state.get(key), dict):
            state = state[key]
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise MiburiError(f"{path}: not a state dict of tensors")
    # Lightning checkpoints prefix the module's attribute name.
    if state and all(k.startswith("model.") for k in state):
        state = {k[len("model.") :]: v for k, v in state.items()}
    return state


def load_into(model: nn.Module, path: str | Path, *, adapt=None) -> nn.Module:
    """`path`'s weights into `model`; `adapt(state) -> state` first reshapes them (widen_input)."""
    state = load_state(path)
    if adapt is not None:
        state = adapt(state)
    bad = [k for k, v in state.items() if v.is_floating_point() and not bool(torch.isfinite(v).all())]
    if bad:  # they would compute NaN flow, and every command downstream would be noise
        raise MiburiError(f"{path}: {len(bad)} tensors hold NaN or inf (e.g. {bad[0]}); not usable weights")
    name = f"{getattr(model, 'model_name', type(model).__name__)} (width {getattr(model, 'width', '?')})"
    try:
        missing, unexpected = model.load_state_dict(state, strict=False)
    except RuntimeError as exc:  # a tensor of another shape: other width or another network
        first = next((ln.strip() for ln in str(exc).splitlines() if "size mismatch" in ln), str(exc)[:160])
        raise MiburiError(f"{path}: weights do not fit {name}: {first}") from None
    if missing or unexpected:
        sample = (list(missing) + list(unexpected))[:3]
        raise MiburiError(f"{path}: weights do not fit {name}: {len(missing)} missing, {len(unexpected)} unexpected keys, "
                          f"e.g. {sample}")
    return model
