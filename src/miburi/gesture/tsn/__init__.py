"""TSN's optical-flow branch: backbones, the segment network, sampling and input transforms."""

from .bninception import BNInception
from .model import BACKBONES, DEFAULT_INPUT, TSN, create_backbone
from .sampling import eval_offsets, snippet_fields, train_offsets
from .small import SmallFlowNet
from .transforms import center_crop, flip, normalize, ten_crop, test_transform, train_transform

__all__ = [
    "BNInception", "SmallFlowNet", "TSN", "BACKBONES", "DEFAULT_INPUT", "create_backbone",
    "train_offsets", "eval_offsets", "snippet_fields",
    "train_transform", "test_transform", "center_crop", "ten_crop", "flip", "normalize",
]
