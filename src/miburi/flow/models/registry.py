"""Name -> builder registry, as timm/ptlflow do, so every command takes a model by name."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import torch.nn as nn

from miburi.errors import MiburiError


@dataclass(frozen=True)
class ModelInfo:
    name: str
    builder: Callable[..., nn.Module]
    paper_name: str
    paper_params: float | None = None  # Table III of the paper, in parameters
    paper_seconds: float | None = None  # Table III runtime on a TITAN X
    paper_chairs_epe: float | None = None  # Table III, FlyingChairs EPE
    tags: tuple[str, ...] = field(default_factory=tuple)


_REGISTRY: dict[str, ModelInfo] = {}


def register_model(info: ModelInfo) -> ModelInfo:
    if info.name in _REGISTRY:
        raise ValueError(f"model {info.name!r} registered twice")
    _REGISTRY[info.name] = info
    return info


def list_models() -> list[str]:
    return list(_REGISTRY)


def model_info(name: str) -> ModelInfo:
    key = name.lower()
    if key not in _REGISTRY:
        raise MiburiError(f"unknown flow model {name!r}; known: {', '.join(_REGISTRY)}")
    return _REGISTRY[key]


MAX_WIDTH = 2.0


def create_model(name: str, width: float = 1.0, **kwargs) -> nn.Module:
    """Build a registered network; `width` scales every channel count (1.0 = the paper's size).

    Other keywords: `init` (flow.models.init) and the FlowNet family's architecture options
    (flownet.ARCH_DEFAULTS), which the built model lists in `model.arch` when not the defaults.
    """
    info = model_info(name)
    try:
        width = float(width)
    except (TypeError, ValueError):
        raise MiburiError(f"width must be a number, got {width!r}") from None
    if not width > 0 or width > MAX_WIDTH:
        raise MiburiError(f"width must be in (0, {MAX_WIDTH:g}], got {width!r}: the paper's networks are width 1, and "
                          f"memory and time grow with its square (width 7 took 9.5 GB and 90 s a pair here)")
    arch = {k: v for k, v in kwargs.items() if k != "init"}
    try:
        model = info.builder(width=width, **kwargs)
    except TypeError:
        if not arch:
            raise
        raise MiburiError(f"{info.name} takes no architecture options (got {', '.join(sorted(arch))})") from None
    except ValueError as exc:
        raise MiburiError(f"{info.name}: {exc}") from None
    model.arch = dict(getattr(model, "arch", {}))
    model.model_name = info.name
    model.width = width
    return model
