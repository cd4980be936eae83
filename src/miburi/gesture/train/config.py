"""What a TSN training run is: one dataclass, stored in every checkpoint, so `--resume` needs
no flags; plus TSN's optimisation recipe (SGD, lr steps x0.1, gradient clipping)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from miburi.errors import MiburiError
from miburi.gesture.tsn.model import BACKBONES, CONSENSUS, DEFAULT_INPUT
from miburi.utils.training import StoredConfig

CACHE_PREFIX = "cache:"
OPTIMIZERS = ("sgd", "adam")
DEFAULT_LR = {"sgd": 0.005, "adam": 1e-3}  # TSN's flow-branch lr; Adam's usual default
LR_DROPS = (0.6, 0.9)  # TSN flow: x0.1 at 12k and 18k of 20k iterations
CLIP_GRAD = 20.0  # TSN's gradient-norm clip for the flow branch
# settings that decide the model, the data order or the optimisation: fixed once a run started
FIXED_ON_RESUME = ("dataset", "flow", "flow_weights", "flow_size", "flow_pool", "backbone", "segments", "length", "input_size", "dropout",
                   "end_to_end", "batch", "lr", "flow_lr", "optimizer", "weight_decay", "seed", "partial_bn",
                   "rgb_weights", "flow_loss", "init", "consensus", "partial_none")
DEFAULT_FLOW_SIZE = {"bninception": (340, 256), "small": (170, 128)}  # (W, H), TSN's 340x256 or half


@dataclass
class TSNTrainConfig(StoredConfig):
    dataset: str
    flow: str  # a flow method name, or cache:DIR
    out: str
    flow_weights: str | None = None
    flow_size: tuple[int, int] | None = None  # (W, H) frames are decoded at for on-the-fly flow
    flow_pool: int = 1  # on-the-fly flow is average-pooled by this factor (miburi.flow.pooled)
    backbone: str = "small"
    segments: int = 3
    length: int = 5
    input_size: int | None = None  # None: the backbone's default (224 / 112)
    end_to_end: bool = False
    dropout: float = 0.7  # TSN's, before the classifier
    consensus: str = "avg"  # TSN's average, or "order": a classifier per segment (gesture.tsn.model)
    partial_none: float = 0.0  # share of gesture samples cut to a part of the gesture and labelled none
    steps: int | None = None
    epochs: float | None = None
    batch: int = 8
    lr: float | None = None
    flow_lr: float = 1e-5
    optimizer: str = "sgd"
    weight_decay: float = 5e-4
    partial_bn: str = "auto"  # auto: on iff the backbone starts from RGB pre-training
    rgb_weights: str | None = None
    init: str | None = None  # a trained model folder whose TSN weights the run starts from
    flow_loss: float = 0.1  # weight of the GT flow EPE in end-to-end mode, where GT exists
    precision: str = "auto"
    devices: int | str = 1
    workers: int = 0
    seed: int = 0
    log_every: int = 10
    ckpt_every: int = 100
    progress: bool = True
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.backbone not in BACKBONES:
            raise MiburiError(f"--backbone must be one of {', '.join(BACKBONES)}, got {self.backbone!r}")
        if self.consensus not in CONSENSUS:
            raise MiburiError(f"--consensus must be one of {', '.join(CONSENSUS)}, got {self.consensus!r}")
        if self.optimizer not in OPTIMIZERS:
            raise MiburiError(f"--optimizer must be one of {', '.join(OPTIMIZERS)}, got {self.optimizer!r}")
        if self.partial_bn not in ("auto", "on", "off"):
            raise MiburiError(f"--partial-bn must be auto, on or off, got {self.partial_bn!r}")
        if self.input_size is None:
            self.input_size = DEFAULT_INPUT[self.backbone]
        if self.lr is None:
            self.lr = DEFAULT_LR[self.optimizer]
        if self.flow_size is not None:
            self.flow_size = tuple(int(v) for v in self.flow_size)
        if int(self.flow_pool) < 1:
            raise MiburiError(f"--flow-pool must be >= 1, got {self.flow_pool}")
        if self.end_to_end and self.uses_cache:
            raise MiburiError("--end-to-end trains the flow network, so it needs --flow METHOD, not a cache")
        if not 0.0 <= float(self.dropout) < 1.0:
            raise MiburiError(f"--dropout must be in [0, 1), got {self.dropout}")
        if not 0.0 <= float(self.partial_none) < 1.0:
            raise MiburiError(f"--partial-none must be in [0, 1), got {self.partial_none}")
        if self.input_size < 16:
            raise MiburiError(f"--input-size must be >= 16, got {self.input_size}")
        if self.steps is not None and self.epochs is not None:
            raise MiburiError("give --steps or --epochs, not both")

    @property
    def uses_cache(self) -> bool:
        return self.flow.startswith(CACHE_PREFIX)

    @property
    def cache_dir(self) -> Path:
        return Path(self.flow[len(CACHE_PREFIX):])

    @property
    def frames_size(self) -> tuple[int, int]:
        return tuple(self.flow_size) if self.flow_size else DEFAULT_FLOW_SIZE[self.backbone]

    def use_partial_bn(self) -> bool:
        return self.partial_bn == "on" or (self.partial_bn == "auto" and self.rgb_weights is not None)

    def total_steps(self, videos: int) -> int:
        if self.steps is not None:
            return int(self.steps)
        epochs = 80.0 if self.epochs is None else float(self.epochs)
        return max(1, math.ceil(epochs * videos / self.batch))


def lr_at(base: float, step: int, total: int) -> float:
    """TSN's step schedule, at the same fractions of however many steps the run has."""
    return base * 0.1 ** sum(step >= round(f * total) for f in LR_DROPS)
