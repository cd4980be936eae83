"""What a training run is: one dataclass, stored in every checkpoint, so `--resume` needs no flags."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from miburi.errors import MiburiError
from miburi.flow.losses import LOSS_WEIGHTS
from miburi.flow.models.init import INITS
from miburi.flow.precision import PRECISIONS, accelerator, cpu_has_bf16, resolve_precision  # noqa: F401
from miburi.utils.cores import usable_cores
from miburi.utils.training import StoredConfig

# settings that decide the data order or the optimisation: a resumed run may not change them
FIXED_ON_RESUME = ("model", "width", "stem", "group_width", "norm", "plain_from", "prior", "prior_scale", "fine", "dataset", "init", "weight_init", "loss_reduction", "loss_weight", "batch", "crop", "lr", "weight_decay", "schedule", "augment",
                   "seed")


# Bottleneck blocks (NeXt's 1x1-kxk-1x1, Inception's 1x1-reduced branches) sit at zero flow for
# thousands of steps under BatchNorm and leave it under GroupNorm (docs/results.md, the plateau);
# FlowNetRes's dense blocks leave it under BatchNorm, and FlowNetS has no norm layers.
GROUPNORM_BLOCKS = ("next32", "next64", "inc")


def default_norm(model: str) -> str:
    """A new run's --norm when neither the flag nor --init weights give one: GroupNorm for the
    bottleneck networks (BatchNorm, the dataclass default, is what every stored network has)."""
    from miburi.flow.models import model_info

    tags = model_info(model).tags
    return "group" if tags and tags[0] in GROUPNORM_BLOCKS else "batch"


@dataclass
class TrainConfig(StoredConfig):
    model: str
    dataset: str
    out: str
    width: float = 1.0
    stem: str = "block"  # architecture options of the FlowNet family (flow.models.flownet.ARCH_DEFAULTS)
    group_width: int = 1
    norm: str = "batch"
    plain_from: str | None = None
    prior: str | None = None  # a classical first stage the network refines (flow.models.prior)
    prior_scale: int = 1  # ... at 1/prior_scale of the input resolution
    fine: int = 0  # FlowNetS's decoder on to 1/2 (1) or 1/1 (2) by correcting stages (flow.models.head_fine)
    init: str | None = None  # weights to start from (fine-tuning); None: random, seeded
    weight_init: str = "flownet"  # how random weights start (flow.models.init): flownet, or torch's defaults
    val: str | None = None
    val_limit: int | None = None
    steps: int | None = None  # None: the schedule's own length (scaled: 2000)
    batch: int = 8
    crop: tuple[int, int] = (320, 448)  # H, W
    lr: float = 1e-4
    weight_decay: float = 4e-4
    loss_reduction: str = "sum"  # per scale: EPE summed over pixels (Caffe FlowNet's) or averaged (flow.losses)
    loss_weight: str = "uniform"  # per pixel: flow.losses.LOSS_WEIGHTS (pixel_weights says how each weighs)
    schedule: str = "scaled"
    augment: str = "flownet"
    precision: str = "auto"
    devices: int = 1
    workers: int = 0
    seed: int = 0
    val_every: int = 1000
    log_every: int = 50
    ckpt_every: int = 200
    progress: bool = True
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.crop = tuple(int(v) for v in self.crop)
        if self.loss_reduction not in ("sum", "mean"):
            raise MiburiError(f"--loss-reduction must be sum or mean, got {self.loss_reduction!r}")
        if self.loss_weight not in LOSS_WEIGHTS:
            raise MiburiError(f"--loss-weight must be one of {', '.join(LOSS_WEIGHTS)}, got {self.loss_weight!r}")
        if self.weight_init not in INITS:
            raise MiburiError(f"--weight-init must be one of {', '.join(INITS)}, got {self.weight_init!r}")

    @property
    def arch(self) -> dict:
        """The architecture options that differ from the defaults (what `create_model` takes)."""
        from miburi.flow.models.flownet import ARCH_DEFAULTS

        return {k: getattr(self, k) for k, default in ARCH_DEFAULTS.items() if getattr(self, k) != default}

    @property
    def out_dir(self) -> Path:
        return Path(self.out)


def parse_crop(text: str) -> tuple[int, int]:
    """'HxW' -> (H, W), multiples of 64 not required (the networks pad)."""
    try:
        h, w = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise MiburiError(f"--crop must be HxW, e.g. 320x448, got {text!r}") from None
    if h < 32 or w < 32:
        raise MiburiError(f"--crop must be at least 32x32, got {text}")
    return h, w


def default_workers() -> int:
    """Loader processes: none on a 2-core machine (both cores train), else up to 4."""
    cores = usable_cores()
    return 0 if cores <= 2 else min(4, cores // 2)
