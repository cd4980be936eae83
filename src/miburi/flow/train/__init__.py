"""`miburi flow train`: FlowNet's recipe on Lightning, resumable from any kill, exporting safetensors."""

import warnings

# lightning 2.6 on torch 2.13 warns about a torch-internal deprecation at import; not ours to fix
warnings.filterwarnings("ignore", message=r".*isinstance\(treespec, LeafSpec\).*")

from .checkpoint import load_checkpoint, save_checkpoint
from .config import TrainConfig, parse_crop, resolve_precision
from .export import export_checkpoint, machine_description
from .run import train
from .schedule import Schedule, make_schedule

__all__ = ["Schedule", "TrainConfig", "export_checkpoint", "load_checkpoint", "machine_description", "make_schedule",
           "parse_crop", "resolve_precision", "save_checkpoint", "train"]
