"""One door to every flow method: networks (optionally with weights) and classical ones."""

from __future__ import annotations

from pathlib import Path

import torch.nn as nn

from miburi.errors import MiburiError

from . import classical
from .models import create_model, list_models
from .weights import check_card, load_into, read_card


def list_methods() -> list[str]:
    return list_models() + classical.list_classical()


def load_method(name: str | None = None, *, weights: str | None = None, width: float | None = None,
                pool: int = 1) -> nn.Module:
    """Resolve `name` (+ weights) to a ready module in eval mode; `pool` > 1 average-pools its
    output field by that factor (`miburi.flow.pooled`).

    With only `weights`, the model card beside them names the network and width; a name or
    width that contradicts the card is an error rather than a silent mismatch.
    """
    if int(pool) < 1:
        raise MiburiError(f"flow pool factor must be >= 1, got {pool}")
    if weights and not Path(weights).is_file():  # before the card: a typo is a missing file, not a missing card
        raise MiburiError(f"{weights}: weights file not found")
    card = read_card(weights) if weights else {}
    if name is None:
        name = card.get("model")
        if name is None:
            raise MiburiError(
                f"{weights}: no model card (.json) names the network; pass --model" if weights else "no flow method given"
            )
    key = name.lower()
    if key in classical.list_classical():
        if weights:
            raise MiburiError(f"classical method {name!r} takes no weights (got {weights})")
        return _pooled(classical.create_classical(key).eval(), pool)
    check_card(card, model=name, width=width, where=weights)
    if width is None:
        width = card.get("width") if card.get("width") is not None else 1.0
    if key not in list_models():
        raise MiburiError(f"unknown flow method {name!r}; known: {', '.join(list_methods())}")
    arch = card.get("arch") or {}
    if not isinstance(arch, dict):
        raise MiburiError(f"{weights}: the card's \"arch\" must be an object of architecture options, got {arch!r}")
    model = create_model(key, width=width, **arch)
    if weights:
        load_into(model, weights)
    model.card, model.weights_file = card, weights
    return _pooled(model.eval(), pool)


def _pooled(method: nn.Module, pool: int) -> nn.Module:
    if int(pool) == 1:
        return method
    from .pooled import PooledFlow

    return PooledFlow(method, int(pool)).eval()


def post_steps(method: nn.Module) -> dict:
    """What `load_method` wrapped around a method ({"pool": N}), so another method can be given
    the same (`load_method(other, **post_steps(m))`)."""
    from .pooled import unpooled

    return {"pool": unpooled(method)[1]}


def image_tensor(image):
    """uint8 (H,W,3) RGB -> float (1,3,H,W) in [0,1], the input every method takes."""
    import numpy as np
    import torch

    arr = np.ascontiguousarray(image)
    return torch.from_numpy(arr).permute(2, 0, 1)[None].float().div_(255.0)


def estimate(method: nn.Module, image1, image2):
    """Flow between two uint8 RGB images as a float32 (H,W,2) array."""
    import torch

    if image1.shape != image2.shape:
        raise MiburiError(f"images differ in size: {image1.shape[1]}x{image1.shape[0]} vs {image2.shape[1]}x{image2.shape[0]}")
    with torch.inference_mode():
        flow = method(image_tensor(image1), image_tensor(image2))["flow"][0]
    if not bool(torch.isfinite(flow).all()):  # finite but huge weights overflow: NaN flow is no answer
        where = getattr(method, "weights_file", None) or getattr(method, "model_name", None) or type(method).__name__
        raise MiburiError(f"{where}: the network's output is not finite (NaN/inf); these weights are not usable")
    return flow.permute(1, 2, 0).float().numpy()
